/*
 * rig.c: drive a glTF rig with generated motion through the C API (include/dfn.h).
 *
 *   rig [MODEL.dfn] [RIG.glb]
 *
 * Loads a model (default assets/models/cmu-mixed.dfn) and a glTF rig (default
 * assets/mannequin.glb), binds the rig's skin to the model's skeleton, prints the humanoid bone
 * map, then streams one character for 5 s at a variable frame rate (dt between 1/144 s and
 * 1/24 s) and, every frame, retargets the interpolated pose onto the rig: the glTF local
 * transform (TRS) of every joint and its skinning matrix, what an engine uploads for a skinned
 * mesh. Prints a few joint local rotations and one joint's skinning matrix every second. Also
 * describes the same skeleton from plain arrays (dfn_rig_new, as an engine fills a rig from
 * its own skeleton) and checks that it gives the same local transforms.
 *
 * Build (Linux, static library; see docs/c-api.md):
 *   cargo build -p dfn-ffi --release
 *   cc -std=c99 -Wall -Wextra -Werror -Iinclude examples/c/rig.c \
 *      target/release/libdfn.a -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc -o rig
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */

#include "dfn.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define DEFAULT_MODEL "assets/models/cmu-mixed.dfn"
#define DEFAULT_RIG "assets/mannequin.glb"
#define SECONDS 5.0
#define NAME_MAX_LEN 128

static void die(const char *call, dfn_status status) {
    char msg[DFN_ERROR_MESSAGE_MAX];
    size_t n = 0;
    dfn_last_error_message(msg, sizeof msg, &n);
    fprintf(stderr, "rig: %s failed with %s: %s\n", call, dfn_status_name(status), msg);
    exit(1);
}

#define CHECK(call)                                                                            \
    do {                                                                                       \
        dfn_status s_ = (call);                                                                \
        if (s_ != DFN_OK) die(#call, s_);                                                      \
    } while (0)

static void *xmalloc(size_t n) {
    void *p = malloc(n);
    if (!p) {
        fprintf(stderr, "rig: out of memory\n");
        exit(1);
    }
    return p;
}

static double now_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* The rig's joints: names and humanoid bones (glTF joint order). */
typedef struct {
    size_t joints;
    char (*names)[NAME_MAX_LEN];
    char (*bones)[NAME_MAX_LEN]; /* VRM bone name, "" when the joint is not mapped */
    int32_t *parents;            /* -1 for a root joint; not parents-first */
} rig_info;

static rig_info rig_info_of(const dfn_rig *rig) {
    rig_info r;
    CHECK(dfn_rig_joint_count(rig, &r.joints));
    r.names = xmalloc(r.joints * sizeof *r.names);
    r.bones = xmalloc(r.joints * sizeof *r.bones);
    r.parents = xmalloc(r.joints * sizeof *r.parents);
    for (size_t j = 0; j < r.joints; j++) {
        size_t n = 0;
        CHECK(dfn_rig_joint_name(rig, j, r.names[j], NAME_MAX_LEN, &n));
        CHECK(dfn_rig_joint_bone(rig, j, r.bones[j], NAME_MAX_LEN, &n));
    }
    CHECK(dfn_rig_joint_parents(rig, r.parents, r.joints));
    return r;
}

static void rig_info_free(rig_info *r) {
    free(r->names);
    free(r->bones);
    free(r->parents);
}

/* The glTF joint mapped to a VRM humanoid bone, or (size_t)-1. */
static size_t joint_of_bone(const rig_info *r, const char *bone) {
    for (size_t j = 0; j < r->joints; j++)
        if (strcmp(r->bones[j], bone) == 0) return j;
    return (size_t)-1;
}

int main(int argc, char **argv) {
    const char *model_path = argc > 1 ? argv[1] : DEFAULT_MODEL;
    const char *rig_path = argc > 2 ? argv[2] : DEFAULT_RIG;

    if (dfn_abi_version() / 1000 != DFN_ABI_VERSION / 1000) {
        fprintf(stderr, "rig: libdfn %s does not match dfn.h\n", dfn_version());
        return 1;
    }

    dfn_model *model = NULL;
    dfn_status st = dfn_model_load_file(model_path, &model);
    if (st != DFN_OK) {
        char msg[DFN_ERROR_MESSAGE_MAX];
        size_t n = 0;
        dfn_last_error_message(msg, sizeof msg, &n);
        fprintf(stderr, "rig: %s (%s)\n", msg, dfn_status_name(st));
        fprintf(stderr, "  a test model: cargo run -p dfn-cli -- fixture --out fixture.dfn\n");
        return 1;
    }

    /* Bind the rig's first skin with automatic bone matching (no bone map file). A rig that is
     * not a humanoid fails with DFN_ERR_NOT_HUMANOID and a message listing the missing bones. */
    dfn_rig *rig = NULL;
    st = dfn_rig_load_file(rig_path, model, NULL, NULL, &rig);
    if (st != DFN_OK) die("dfn_rig_load_file", st);

    rig_info info = rig_info_of(rig);
    size_t hips = 0;
    float root_scale = 0.0f;
    CHECK(dfn_rig_hips_joint(rig, &hips));
    CHECK(dfn_rig_root_scale(rig, &root_scale));
    printf("libdfn %s: rig %s, %zu joints, hips = joint %zu (%s), root scale %.4f\n",
           dfn_version(), rig_path, info.joints, hips, info.names[hips], (double)root_scale);
    printf("bone map:");
    for (size_t j = 0, k = 0; j < info.joints; j++) {
        if (info.bones[j][0] == '\0') continue;
        printf("%s %s <- %s", k++ % 4 ? "," : "\n ", info.bones[j], info.names[j]);
    }
    printf("\n");

    /* The same skeleton from plain arrays, as an engine describes its own skeleton: names,
     * parents (-1 for roots, any order), rest local TRS; NULL inverse bind matrices (then the
     * inverses of the rest world transforms) and NULL parent offsets (identity). */
    dfn_rig *array_rig = NULL;
    {
        const char **names = xmalloc(info.joints * sizeof *names);
        dfn_trs *rest = xmalloc(info.joints * sizeof *rest);
        float *tr = xmalloc(3 * info.joints * sizeof *tr);
        float *rot = xmalloc(4 * info.joints * sizeof *rot);
        float *sc = xmalloc(3 * info.joints * sizeof *sc);
        CHECK(dfn_rig_rest_pose(rig, rest, info.joints));
        for (size_t j = 0; j < info.joints; j++) {
            names[j] = info.names[j];
            memcpy(tr + 3 * j, rest[j].translation, sizeof rest[j].translation);
            memcpy(rot + 4 * j, rest[j].rotation, sizeof rest[j].rotation);
            memcpy(sc + 3 * j, rest[j].scale, sizeof rest[j].scale);
        }
        CHECK(dfn_rig_new(info.joints, names, info.parents, tr, rot, sc, NULL, NULL, model, NULL,
                          &array_rig));
        free(names);
        free(rest);
        free(tr);
        free(rot);
        free(sc);
    }

    /* One character; the model handle is no longer needed (the character and the rig hold what
     * they need). One scratch per character (or per thread); the rig itself is shareable. */
    dfn_character *c = NULL;
    dfn_rig_scratch *scratch = NULL;
    dfn_character_options opts;
    CHECK(dfn_character_options_default(&opts)); /* seed state 0 */
    opts.rng_seed = 1;
    CHECK(dfn_character_new(model, &opts, &c));
    CHECK(dfn_rig_scratch_new(rig, &scratch));
    dfn_rig_scratch *array_scratch = NULL;
    CHECK(dfn_rig_scratch_new(array_rig, &array_scratch));
    dfn_model_free(model);
    model = NULL;

    /* Per-frame output buffers, allocated once. */
    dfn_trs *local = xmalloc(info.joints * sizeof *local);
    float *skinning = xmalloc(16 * info.joints * sizeof *skinning);

    static const char *const shown[] = {"hips", "leftUpperArm", "rightLowerLeg", "head"};
    size_t hand = joint_of_bone(&info, "leftHand");
    if (hand == (size_t)-1) hand = hips;

    double t = 0.0, next_print = 0.0, apply_s = 0.0;
    unsigned long frames = 0, seed = 12345;
    while (t < SECONDS) {
        seed = seed * 1103515245ul + 12345ul;
        double dt = 1.0 / 144.0 + (1.0 / 24.0 - 1.0 / 144.0) * (double)((seed >> 16) % 1000) / 999.0;
        t += dt;
        frames++;

        uint32_t ran = 0;
        CHECK(dfn_character_advance(c, dt, &ran));

        /* Render: the pose between the last two ticks, retargeted onto the rig. */
        float alpha = 0.0f;
        CHECK(dfn_character_alpha(c, &alpha));
        double a0 = now_seconds();
        CHECK(dfn_rig_apply(rig, scratch, c, alpha, local, info.joints, skinning, info.joints));
        apply_s += now_seconds() - a0;
        /* Engine side: node of joint j <- local[j] (translation, rotation, scale); the skin's
         * joint matrices <- skinning[16 * j ...] (column-major, scene space). */

        if (t >= next_print) {
            printf("t = %4.2f s (frame %lu, alpha %.2f)\n", t, frames, (double)alpha);
            for (size_t i = 0; i < sizeof shown / sizeof *shown; i++) {
                size_t j = joint_of_bone(&info, shown[i]);
                if (j == (size_t)-1) continue;
                const dfn_trs *l = &local[j];
                printf("  %-13s %-24s rotation (%+.4f %+.4f %+.4f %+.4f)", shown[i],
                       info.names[j], (double)l->rotation[0], (double)l->rotation[1],
                       (double)l->rotation[2], (double)l->rotation[3]);
                if (j == hips)
                    printf(" translation (%+.3f %+.3f %+.3f)", (double)l->translation[0],
                           (double)l->translation[1], (double)l->translation[2]);
                printf("\n");
            }
            const float *m = skinning + 16 * hand;
            printf("  skinning matrix of %s (%s), rows:\n", info.names[hand], info.bones[hand]);
            for (int r = 0; r < 4; r++) /* column-major: element (r, c) is m[4 * c + r] */
                printf("    [%+.4f %+.4f %+.4f %+.4f]\n", (double)m[r], (double)m[4 + r],
                       (double)m[8 + r], (double)m[12 + r]);
            next_print += 1.0;
        }
    }

    /* The current tick's pose (alpha 1; alpha is clamped to [0, 1]) instead of the
     * interpolated one. */
    CHECK(dfn_rig_apply(rig, scratch, c, 1.0f, local, info.joints, NULL, 0));
    printf("current tick: hips translation (%+.3f %+.3f %+.3f)\n",
           (double)local[hips].translation[0], (double)local[hips].translation[1],
           (double)local[hips].translation[2]);

    /* The array rig: the same local transforms when the file has no non-joint nodes between
     * its joints (their transforms would be parent_offsets). */
    {
        dfn_trs *local2 = xmalloc(info.joints * sizeof *local2);
        CHECK(dfn_rig_apply(array_rig, array_scratch, c, 1.0f, local2, info.joints, NULL, 0));
        printf("array rig (dfn_rig_new): local transforms %s the glTF rig's\n",
               memcmp(local, local2, info.joints * sizeof *local) == 0 ? "equal" : "differ from");
        free(local2);
    }

    /* Errors come back as a status with a message; nothing is written. */
    st = dfn_rig_apply(rig, scratch, c, 0.5f, local, info.joints - 1, NULL, 0);
    {
        char msg[DFN_ERROR_MESSAGE_MAX];
        size_t n = 0;
        dfn_last_error_message(msg, sizeof msg, &n);
        printf("expected error: %s: %s\n", dfn_status_name(st), msg);
    }

    uint64_t ticks = 0;
    CHECK(dfn_character_ticks(c, &ticks));
    printf("%.2f s in %lu frames, %llu ticks, each frame retargeted onto %zu joints\n", t, frames,
           (unsigned long long)ticks, info.joints);
    /* Timing on stderr: stdout is compared between runs. */
    fprintf(stderr, "dfn_rig_apply: %.2f us mean per frame\n", 1e6 * apply_s / (double)frames);

    free(local);
    free(skinning);
    rig_info_free(&info);
    dfn_rig_scratch_free(scratch);
    dfn_rig_scratch_free(array_scratch);
    dfn_rig_free(rig);
    dfn_rig_free(array_rig);
    dfn_character_free(c);
    return 0;
}
