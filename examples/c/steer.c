/*
 * steer.c: direct a character of a controllable dfn model through the C API (include/dfn.h,
 * docs/control.md): pick a style by name, steer toward the corners of a square one after the
 * other, then along a direction, and print the root positions the character reaches.
 *
 *   steer MODEL.dfn
 *
 * The model must take control (dfn_model_style_count > 0), as the bundled
 * assets/models/dfn-control.dfn does (docs/models.md). A test model with random weights
 * (styles idle and walk; its motion is not natural and does not obey) is written by
 *   cargo run -p dfn-ffi --example write_control_fixture -- control.dfn
 * The output is deterministic: no timing.
 *
 * Build (Linux, static library; see docs/c-api.md):
 *   cargo build -p dfn-ffi --release
 *   cc -std=c99 -Wall -Wextra -Werror -Iinclude examples/c/steer.c \
 *      target/release/libdfn.a -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc -o steer
 */
#include "dfn.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NAME_MAX_LEN 64
#define FRAME_DT (1.0 / 60.0)
#define SECONDS_PER_WAYPOINT 8.0
#define SPEED 1.2f

static void die(const char *call, dfn_status status) {
    char msg[DFN_ERROR_MESSAGE_MAX];
    size_t n = 0;
    dfn_last_error_message(msg, sizeof msg, &n);
    fprintf(stderr, "steer: %s failed with %s: %s\n", call, dfn_status_name(status), msg);
    exit(1);
}

#define CHECK(call)                                                                            \
    do {                                                                                       \
        dfn_status s_ = (call);                                                                \
        if (s_ != DFN_OK) die(#call, s_);                                                      \
    } while (0)

/* An expected failure: print its status and message. */
static void expect_error(const char *what, dfn_status status) {
    char msg[DFN_ERROR_MESSAGE_MAX];
    size_t n = 0;
    if (status == DFN_OK) {
        fprintf(stderr, "steer: %s unexpectedly succeeded\n", what);
        exit(1);
    }
    dfn_last_error_message(msg, sizeof msg, &n);
    printf("expected error (%s): %s: %s\n", what, dfn_status_name(status), msg);
}

/* The root transform's ground position and yaw (the rotation is about +Y only). */
static void root_of(const dfn_character *c, dfn_transform *joints, size_t n, float *x, float *z,
                    float *yaw) {
    dfn_transform root;
    CHECK(dfn_character_pose(c, joints, n, &root));
    *x = root.translation[0];
    *z = root.translation[2];
    *yaw = 2.0f * atan2f(root.rotation[1], root.rotation[3]);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: steer MODEL.dfn (a model with control)\n");
        return 2;
    }
    if (dfn_abi_version() / 1000 != DFN_ABI_VERSION / 1000) {
        fprintf(stderr, "steer: libdfn %s does not match dfn.h\n", dfn_version());
        return 1;
    }
    dfn_model *model = NULL;
    CHECK(dfn_model_load_file(argv[1], &model));

    /* The styles the model was trained with, and what its data supports for each. */
    size_t styles = 0;
    CHECK(dfn_model_style_count(model, &styles));
    if (styles == 0) {
        fprintf(stderr, "steer: %s takes no control (no styles); see the comment at the top\n",
                argv[1]);
        dfn_model_free(model);
        return 1;
    }
    printf("%s: %zu styles\n", argv[1], styles);
    for (size_t i = 0; i < styles; i++) {
        char name[NAME_MAX_LEN];
        size_t n = 0;
        float speed[2], turn[2];
        CHECK(dfn_model_style_name(model, i, name, sizeof name, &n));
        CHECK(dfn_model_style_ranges(model, i, speed, turn));
        printf("  style %zu %-8s speed %.2f..%.2f m/s, turn %+.2f..%+.2f rad/s\n", i, name,
               speed[0], speed[1], turn[0], turn[1]);
    }

    /* A style by name (the last style when the model has no "walk"), and the first style's
     * name for later. */
    size_t walk = styles - 1, n = 0;
    if (dfn_model_style_index(model, "walk", &walk) != DFN_OK) walk = styles - 1;
    char first_style[NAME_MAX_LEN];
    CHECK(dfn_model_style_name(model, 0, first_style, sizeof first_style, &n));
    dfn_character_options o;
    CHECK(dfn_character_options_default(&o));
    o.rng_seed = 7;
    o.control.style = (int32_t)walk; /* from the first tick on */
    o.seed_state_name = "walk";      /* start walking (the bundled model has this seed state) */
    dfn_character *c = NULL;
    if (dfn_character_new(model, &o, &c) != DFN_OK) {
        o.seed_state_name = NULL; /* no such seed state: the model's first */
        CHECK(dfn_character_new(model, &o, &c));
    }
    dfn_model_free(model); /* the character keeps it alive */

    size_t joints = 0;
    CHECK(dfn_character_joint_count(c, &joints));
    dfn_transform *pose = malloc(joints * sizeof *pose);
    if (!pose) return 1;

    /* Toward the corners of a 3 m square, one after the other: the next corner when the root
     * is within 0.5 m of the current one or after SECONDS_PER_WAYPOINT. */
    static const float square[4][2] = {{0.0f, 3.0f}, {3.0f, 3.0f}, {3.0f, 0.0f}, {0.0f, 0.0f}};
    double t = 0.0;
    float x, z, yaw, px, pz, path = 0.0f;
    uint32_t ran = 0;
    root_of(c, pose, joints, &px, &pz, &yaw);
    printf("start: root (%+.2f, %+.2f) yaw %+.2f\n", px, pz, yaw);
    for (int k = 0; k < 4; k++) {
        const float *w = square[k];
        CHECK(dfn_character_steer_toward(c, w[0], w[1], SPEED));
        double t0 = t, next_print = t + 2.0;
        float d = 0.0f;
        for (;;) {
            CHECK(dfn_character_advance(c, FRAME_DT, &ran));
            t += FRAME_DT;
            root_of(c, pose, joints, &x, &z, &yaw);
            path += hypotf(x - px, z - pz);
            px = x, pz = z;
            d = hypotf(w[0] - x, w[1] - z);
            if (t >= next_print) {
                printf("  t = %5.2f s: root (%+.2f, %+.2f) yaw %+.2f, %.2f m to corner %d\n", t,
                       x, z, yaw, d, k);
                next_print += 2.0;
            }
            if (d < 0.5f || t - t0 >= SECONDS_PER_WAYPOINT) break;
        }
        printf("corner %d (%+.1f, %+.1f): %s after %.2f s, root (%+.2f, %+.2f) yaw %+.2f\n", k,
               w[0], w[1], d < 0.5f ? "reached" : "gave up", t - t0, x, z, yaw);
    }

    /* Along a direction for 3 s (style changed by name on the way), then free again. */
    dfn_steering st;
    CHECK(dfn_character_steer_along(c, -1.0f, 1.0f, SPEED));
    CHECK(dfn_character_steering(c, &st));
    printf("steering kind %u along (%+.1f, %+.1f) at %.1f m/s\n", (unsigned)st.kind, st.xz[0],
           st.xz[1], st.speed);
    for (int i = 0; i < 180; i++) {
        if (i == 90) {
            CHECK(dfn_character_set_style_by_name(c, first_style));
            root_of(c, pose, joints, &x, &z, &yaw);
            printf("  style %s from root (%+.2f, %+.2f) yaw %+.2f\n", first_style, x, z, yaw);
        }
        CHECK(dfn_character_advance(c, FRAME_DT, &ran));
        t += FRAME_DT;
    }
    root_of(c, pose, joints, &x, &z, &yaw);
    printf("along: root (%+.2f, %+.2f) yaw %+.2f\n", x, z, yaw);

    /* The steering is part of the snapshot: restoring and continuing gives the same root. */
    size_t size = 0, written = 0;
    CHECK(dfn_character_snapshot_size(c, &size));
    uint8_t *snap = malloc(size);
    if (!snap) return 1;
    CHECK(dfn_character_snapshot(c, snap, size, &written));
    float ax, az, ayaw, bx, bz, byaw;
    CHECK(dfn_character_advance(c, 1.0, &ran));
    root_of(c, pose, joints, &ax, &az, &ayaw);
    CHECK(dfn_character_steer_off(c)); /* changed after the snapshot... */
    CHECK(dfn_character_restore(c, snap, written)); /* ...and restored with it */
    CHECK(dfn_character_advance(c, 1.0, &ran));
    root_of(c, pose, joints, &bx, &bz, &byaw);
    int same = ax == bx && az == bz && ayaw == byaw;
    printf("snapshot with steering: %zu bytes; restore reproduces the stream: %s\n", written,
           same ? "yes" : "NO");
    free(snap);
    CHECK(dfn_character_steer_off(c));

    dfn_control ctl;
    CHECK(dfn_character_control(c, &ctl));
    printf("control: style %d, velocity %s, turn %s\n", (int)ctl.style,
           ctl.has_velocity ? "set" : "none", ctl.has_turn ? "set" : "none");

    /* Bad commands come back as a status with a message; nothing changes. */
    expect_error("NaN target", dfn_character_steer_toward(c, NAN, 0.0f, SPEED));
    expect_error("zero direction", dfn_character_steer_along(c, 0.0f, 0.0f, SPEED));
    expect_error("unknown style", dfn_character_set_style_by_name(c, "moonwalk"));
    dfn_control bad = ctl;
    bad.has_velocity = 1;
    bad.velocity[0] = NAN;
    expect_error("NaN velocity", dfn_character_set_control(c, &bad));

    uint64_t ticks = 0, faults = 0;
    CHECK(dfn_character_ticks(c, &ticks));
    CHECK(dfn_character_fault_ticks(c, &faults));
    printf("steer: done: %.2f s, %llu ticks, %llu fault ticks, path %.2f m, root (%+.2f, %+.2f)\n",
           t, (unsigned long long)ticks, (unsigned long long)faults, path, x, z);
    free(pose);
    dfn_character_free(c);
    return same ? 0 : 1;
}
