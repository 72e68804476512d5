/*
 * stream.c: stream generated motion from a dfn model through the C API (include/dfn.h).
 *
 *   stream [MODEL.dfn] [OUT.bvh]
 *
 * Loads a model (default assets/models/cmu-mixed.dfn), creates two characters with different
 * seeds, runs 10 s of a game loop at a variable frame rate (dt between 1/144 s and 1/24 s),
 * prints a few joint world positions and the time per tick, checks snapshot/restore, and
 * writes character A's motion (every tick) as a BVH on the model's canonical skeleton with its
 * own C code: hips with 6 channels, every other joint with Zrotation Yrotation Xrotation.
 *
 * Build (Linux, static library; see docs/c-api.md):
 *   cargo build -p dfn-ffi --release
 *   cc -std=c99 -Wall -Wextra -Werror -Iinclude examples/c/stream.c \
 *      target/release/libdfn.a -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc -o stream
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */

#include "dfn.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define DEFAULT_MODEL "assets/models/cmu-mixed.dfn"
#define DEFAULT_BVH "stream.bvh"
#define SECONDS 10.0
#define NAME_MAX_LEN 64

/* ------------------------------------------------------------------------------------------ */
/* Error handling: every dfn call returns a dfn_status; the message says what went wrong.     */

static void die(const char *call, dfn_status status) {
    char msg[DFN_ERROR_MESSAGE_MAX];
    size_t n = 0;
    dfn_last_error_message(msg, sizeof msg, &n);
    fprintf(stderr, "stream: %s failed with %s: %s\n", call, dfn_status_name(status), msg);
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
        fprintf(stderr, "stream: out of memory\n");
        exit(1);
    }
    return p;
}

static double now_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* ------------------------------------------------------------------------------------------ */
/* Quaternions [x, y, z, w] (right-handed, Y up).                                              */

static void quat_mul(const float a[4], const float b[4], float out[4]) {
    float r[4];
    r[0] = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
    r[1] = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
    r[2] = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
    r[3] = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
    memcpy(out, r, sizeof r);
}

static void quat_rotate(const float q[4], const float v[3], float out[3]) {
    /* v' = v + 2 w (u x v) + 2 u x (u x v), u = q.xyz */
    float u[3] = {q[0], q[1], q[2]};
    float t[3] = {2.0f * (u[1] * v[2] - u[2] * v[1]), 2.0f * (u[2] * v[0] - u[0] * v[2]),
                  2.0f * (u[0] * v[1] - u[1] * v[0])};
    float r[3] = {v[0] + q[3] * t[0] + (u[1] * t[2] - u[2] * t[1]),
                  v[1] + q[3] * t[1] + (u[2] * t[0] - u[0] * t[2]),
                  v[2] + q[3] * t[2] + (u[0] * t[1] - u[1] * t[0])};
    memcpy(out, r, sizeof r);
}

/* Euler angles in degrees [z, y, x] with R = Rz(z) * Ry(y) * Rx(x): what the BVH channels
 * "Zrotation Yrotation Xrotation" mean. */
static void quat_to_zyx_deg(const float q_in[4], double out[3]) {
    double x = q_in[0], y = q_in[1], z = q_in[2], w = q_in[3];
    double n = sqrt(x * x + y * y + z * z + w * w);
    if (!(n > 0.0) || !isfinite(n)) {
        out[0] = out[1] = out[2] = 0.0;
        return;
    }
    x /= n, y /= n, z /= n, w /= n;
    const double r00 = 1.0 - 2.0 * (y * y + z * z), r01 = 2.0 * (x * y - w * z);
    const double r10 = 2.0 * (x * y + w * z), r11 = 1.0 - 2.0 * (x * x + z * z);
    const double r20 = 2.0 * (x * z - w * y), r21 = 2.0 * (y * z + w * x);
    const double r22 = 1.0 - 2.0 * (x * x + y * y);
    const double rad = 180.0 / 3.14159265358979323846;
    double sy = -r20;
    if (sy > 1.0) sy = 1.0;
    if (sy < -1.0) sy = -1.0;
    if (hypot(r00, r10) > 1e-9) {
        out[0] = atan2(r10, r00) * rad;
        out[1] = asin(sy) * rad;
        out[2] = atan2(r21, r22) * rad;
    } else { /* gimbal lock: put the whole rotation about the shared axis into Z */
        out[0] = atan2(-r01, r11) * rad;
        out[1] = asin(sy) * rad;
        out[2] = 0.0;
    }
}

/* ------------------------------------------------------------------------------------------ */
/* The model's canonical skeleton, from the model queries.                                     */

typedef struct {
    size_t joints;
    char (*names)[NAME_MAX_LEN];
    int32_t *parents;
    dfn_transform *rest; /* translation = bone offset in the parent's frame */
    size_t *order;       /* depth-first order (the BVH's channel order) */
} skeleton;

static size_t dfs(const skeleton *s, size_t j, size_t at) {
    s->order[at++] = j;
    for (size_t c = j + 1; c < s->joints; c++)
        if (s->parents[c] == (int32_t)j) at = dfs(s, c, at);
    return at;
}

static skeleton skeleton_of(const dfn_model *model) {
    skeleton s;
    CHECK(dfn_model_joint_count(model, &s.joints));
    s.names = xmalloc(s.joints * sizeof *s.names);
    s.parents = xmalloc(s.joints * sizeof *s.parents);
    s.rest = xmalloc(s.joints * sizeof *s.rest);
    s.order = xmalloc(s.joints * sizeof *s.order);
    for (size_t j = 0; j < s.joints; j++) {
        size_t n = 0;
        CHECK(dfn_model_joint_name(model, j, s.names[j], NAME_MAX_LEN, &n));
    }
    CHECK(dfn_model_joint_parents(model, s.parents, s.joints));
    CHECK(dfn_model_rest_pose(model, s.rest, s.joints));
    dfs(&s, 0, 0);
    return s;
}

static void skeleton_free(skeleton *s) {
    free(s->names);
    free(s->parents);
    free(s->rest);
    free(s->order);
}

static size_t joint_named(const skeleton *s, const char *name) {
    for (size_t j = 0; j < s->joints; j++)
        if (strcmp(s->names[j], name) == 0) return j;
    return 0;
}

/* ------------------------------------------------------------------------------------------ */
/* Recording: one frame per tick (root transform + local joint transforms).                   */

typedef struct {
    size_t joints, frames, capacity;
    dfn_transform *data; /* per frame: root, then joints */
} recording;

static void record(recording *r, const dfn_character *c) {
    if (r->frames == r->capacity) {
        r->capacity = r->capacity ? 2 * r->capacity : 512;
        dfn_transform *d = realloc(r->data, r->capacity * (r->joints + 1) * sizeof *d);
        if (!d) {
            fprintf(stderr, "stream: out of memory\n");
            exit(1);
        }
        r->data = d;
    }
    dfn_transform *f = r->data + r->frames * (r->joints + 1);
    CHECK(dfn_character_pose(c, f + 1, r->joints, f));
    r->frames++;
}

static void write_joint(FILE *out, const skeleton *s, size_t j, int depth) {
    const float *o = s->rest[j].translation;
    int has_child = 0;
    fprintf(out, "%*s%s %s\n%*s{\n", 2 * depth, "", j == 0 ? "ROOT" : "JOINT", s->names[j],
            2 * depth, "");
    if (j == 0) {
        fprintf(out, "%*sOFFSET 0 0 0\n", 2 * depth + 2, "");
        fprintf(out, "%*sCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n",
                2 * depth + 2, "");
    } else {
        fprintf(out, "%*sOFFSET %.6f %.6f %.6f\n", 2 * depth + 2, "", o[0], o[1], o[2]);
        fprintf(out, "%*sCHANNELS 3 Zrotation Yrotation Xrotation\n", 2 * depth + 2, "");
    }
    for (size_t c = j + 1; c < s->joints; c++) {
        if (s->parents[c] == (int32_t)j) {
            has_child = 1;
            write_joint(out, s, c, depth + 1);
        }
    }
    if (!has_child) { /* an end site 5 cm along the bone */
        double len = sqrt((double)o[0] * o[0] + (double)o[1] * o[1] + (double)o[2] * o[2]);
        double e[3] = {0.0, 0.05, 0.0};
        if (len > 1e-9)
            for (int k = 0; k < 3; k++) e[k] = 0.05 * o[k] / len;
        fprintf(out, "%*sEnd Site\n%*s{\n%*sOFFSET %.6f %.6f %.6f\n%*s}\n", 2 * depth + 2, "",
                2 * depth + 2, "", 2 * depth + 4, "", e[0], e[1], e[2], 2 * depth + 2, "");
    }
    fprintf(out, "%*s}\n", 2 * depth, "");
}

static int write_bvh(const char *path, const skeleton *s, const recording *r, float rate_hz) {
    FILE *out = fopen(path, "w");
    if (!out) {
        perror(path);
        return 0;
    }
    fprintf(out, "HIERARCHY\n");
    write_joint(out, s, 0, 0);
    fprintf(out, "MOTION\nFrames: %zu\nFrame Time: %.8f\n", r->frames, 1.0 / rate_hz);
    for (size_t i = 0; i < r->frames; i++) {
        const dfn_transform *root = r->data + i * (s->joints + 1);
        const dfn_transform *pose = root + 1;
        /* Hips in the world: the root transform (ground point, yaw) times the hips' local. */
        float q[4], p[3];
        double e[3];
        quat_mul(root->rotation, pose[0].rotation, q);
        quat_rotate(root->rotation, pose[0].translation, p);
        for (int k = 0; k < 3; k++) p[k] += root->translation[k];
        quat_to_zyx_deg(q, e);
        fprintf(out, "%.6f %.6f %.6f %.6f %.6f %.6f", p[0], p[1], p[2], e[0], e[1], e[2]);
        for (size_t k = 1; k < s->joints; k++) {
            quat_to_zyx_deg(pose[s->order[k]].rotation, e);
            fprintf(out, " %.6f %.6f %.6f", e[0], e[1], e[2]);
        }
        fputc('\n', out);
    }
    return fclose(out) == 0;
}

/* ------------------------------------------------------------------------------------------ */

typedef struct {
    double seconds; /* time spent in dfn_character_advance calls that ran ticks */
    double worst;   /* worst time per tick of one call */
    unsigned long ticks;
} tick_stats;

static void timed_advance(dfn_character *c, double dt, tick_stats *st, uint32_t *ran) {
    double t0 = now_seconds();
    CHECK(dfn_character_advance(c, dt, ran));
    double t = now_seconds() - t0;
    if (*ran > 0) {
        st->seconds += t;
        st->ticks += *ran;
        if (t / *ran > st->worst) st->worst = t / *ran;
    }
}

static void print_positions(const char *who, const dfn_character *c, const skeleton *s,
                            float *xyz) {
    static const char *const shown[] = {"Hips", "Head", "LeftHand", "RightFoot"};
    CHECK(dfn_character_world_positions(c, xyz, s->joints));
    printf("  %s", who);
    for (size_t i = 0; i < sizeof shown / sizeof *shown; i++) {
        size_t j = joint_named(s, shown[i]);
        printf("  %s (%+.2f %+.2f %+.2f)", s->names[j], xyz[3 * j], xyz[3 * j + 1],
               xyz[3 * j + 2]);
    }
    printf("\n");
}

int main(int argc, char **argv) {
    const char *model_path = argc > 1 ? argv[1] : DEFAULT_MODEL;
    const char *bvh_path = argc > 2 ? argv[2] : DEFAULT_BVH;

    /* The header and the library must agree (same major.minor while the major is 0). */
    if (dfn_abi_version() / 1000 != DFN_ABI_VERSION / 1000) {
        fprintf(stderr, "stream: libdfn %s does not match dfn.h (ABI %u vs %u)\n", dfn_version(),
                (unsigned)dfn_abi_version(), (unsigned)DFN_ABI_VERSION);
        return 1;
    }

    dfn_model *model = NULL;
    dfn_status st = dfn_model_load_file(model_path, &model);
    if (st != DFN_OK) {
        char msg[DFN_ERROR_MESSAGE_MAX];
        size_t n = 0;
        dfn_last_error_message(msg, sizeof msg, &n);
        fprintf(stderr, "stream: %s (%s)\n", msg, dfn_status_name(st));
        fprintf(stderr, "  a test model: cargo run -p dfn-cli -- fixture --out fixture.dfn\n");
        return 1;
    }

    skeleton skel = skeleton_of(model);
    float rate_hz = 0.0f;
    size_t seeds = 0, params = 0;
    CHECK(dfn_model_rate_hz(model, &rate_hz));
    CHECK(dfn_model_seed_state_count(model, &seeds));
    CHECK(dfn_model_parameter_count(model, &params));
    char first_seed[NAME_MAX_LEN], last_seed[NAME_MAX_LEN];
    size_t n = 0;
    CHECK(dfn_model_seed_state_name(model, 0, first_seed, sizeof first_seed, &n));
    CHECK(dfn_model_seed_state_name(model, seeds - 1, last_seed, sizeof last_seed, &n));
    printf("libdfn %s: %s, %zu joints, %.0f Hz, %zu parameters, %zu seed states\n",
           dfn_version(), model_path, skel.joints, rate_hz, params, seeds);
    printf("A: seed state %s, RNG seed 1; B: seed state %s, RNG seed 2\n", first_seed, last_seed);

    /* Two characters, each set up once by its options (the defaults: seed state 0, RNG seed 0,
     * temperature 1, foot lock on, 30 ticks per advance): A from seed state 0 with RNG seed 1,
     * B from the last seed state, by name, with RNG seed 2. */
    dfn_character *a = NULL, *b = NULL;
    dfn_character_options opts;
    CHECK(dfn_character_options_default(&opts));
    opts.rng_seed = 1;
    CHECK(dfn_character_new(model, &opts, &a));
    CHECK(dfn_character_options_default(&opts));
    opts.seed_state_name = last_seed;
    opts.rng_seed = 2;
    CHECK(dfn_character_new(model, &opts, &b));
    /* The characters keep the model alive: its handle is no longer needed. */
    dfn_model_free(model);
    model = NULL;

    double tick_s = 0.0;
    CHECK(dfn_character_tick_seconds(a, &tick_s));
    dfn_transform *pose = xmalloc(skel.joints * sizeof *pose);
    float *xyz = xmalloc(3 * skel.joints * sizeof *xyz);
    recording rec = {skel.joints, 0, 0, NULL};
    record(&rec, a); /* the first tick's pose */

    /* The game loop: a variable frame time between 1/144 s and 1/24 s. */
    tick_stats sa = {0, 0, 0}, sb = {0, 0, 0};
    double t = 0.0, next_print = 0.0, render_s = 0.0;
    unsigned long frames = 0, seed = 12345;
    while (t < SECONDS) {
        seed = seed * 1103515245ul + 12345ul;
        double dt = 1.0 / 144.0 + (1.0 / 24.0 - 1.0 / 144.0) * (double)((seed >> 16) % 1000) / 999.0;
        t += dt;
        frames++;

        /* A is recorded, so it advances in steps of at most one tick and sees every tick's pose.
         * B is advanced the usual way, once per frame. */
        for (double left = dt; left > 0.0;) {
            double step = left < tick_s ? left : tick_s;
            uint32_t ran = 0;
            timed_advance(a, step, &sa, &ran);
            if (ran > 1) {
                fprintf(stderr, "stream: a step of one tick ran %u ticks\n", (unsigned)ran);
                return 1;
            }
            if (ran) record(&rec, a);
            left -= step;
        }
        uint32_t ran_b = 0;
        timed_advance(b, dt, &sb, &ran_b);

        /* Render: the pose interpolated between the last two ticks. */
        double r0 = now_seconds();
        float alpha = 0.0f;
        dfn_transform root;
        CHECK(dfn_character_alpha(b, &alpha));
        CHECK(dfn_character_interpolated_pose(b, alpha, pose, skel.joints, &root));
        render_s += now_seconds() - r0;

        if (t >= next_print) {
            printf("t = %5.2f s (frame %lu, dt %.4f s, B alpha %.2f)\n", t, frames, dt, alpha);
            print_positions("A", a, &skel, xyz);
            print_positions("B", b, &skel, xyz);
            next_print += 2.0;
        }
    }

    /* Snapshot and restore: continuing from a restored state reproduces the stream. */
    size_t snap_len = 0, written = 0;
    CHECK(dfn_character_snapshot_size(b, &snap_len));
    uint8_t *snap = xmalloc(snap_len);
    float *first = xmalloc(3 * skel.joints * sizeof *first);
    uint32_t ran = 0;
    CHECK(dfn_character_snapshot(b, snap, snap_len, &written));
    CHECK(dfn_character_advance(b, 0.5, &ran));
    CHECK(dfn_character_world_positions(b, first, skel.joints));
    CHECK(dfn_character_restore(b, snap, written));
    CHECK(dfn_character_advance(b, 0.5, &ran));
    CHECK(dfn_character_world_positions(b, xyz, skel.joints));
    int same = memcmp(first, xyz, 3 * skel.joints * sizeof *xyz) == 0;
    printf("snapshot: %zu bytes; restore reproduces the stream: %s\n", written,
           same ? "yes" : "NO");

    /* Errors come back as a status with a message; nothing changes. */
    st = dfn_character_advance(b, -1.0, &ran);
    {
        char msg[DFN_ERROR_MESSAGE_MAX];
        dfn_last_error_message(msg, sizeof msg, &n);
        printf("expected error: %s: %s\n", dfn_status_name(st), msg);
    }

    uint64_t ticks_a = 0, ticks_b = 0, faults = 0;
    CHECK(dfn_character_ticks(a, &ticks_a));
    CHECK(dfn_character_ticks(b, &ticks_b));
    CHECK(dfn_character_fault_ticks(a, &faults));
    printf("%.2f s in %lu frames: A ran %llu ticks, B ran %llu ticks, %llu fault ticks\n", t,
           frames, (unsigned long long)ticks_a, (unsigned long long)ticks_b,
           (unsigned long long)faults);
    printf("per tick: A %.1f us mean, %.1f us worst; B %.1f us mean, %.1f us worst\n",
           1e6 * sa.seconds / (double)(sa.ticks ? sa.ticks : 1), 1e6 * sa.worst,
           1e6 * sb.seconds / (double)(sb.ticks ? sb.ticks : 1), 1e6 * sb.worst);
    printf("interpolated pose read: %.2f us mean per frame\n", 1e6 * render_s / (double)frames);

    int ok = write_bvh(bvh_path, &skel, &rec, rate_hz);
    if (ok) printf("wrote %zu frames of A to %s\n", rec.frames, bvh_path);

    free(snap);
    free(first);
    free(rec.data);
    free(pose);
    free(xyz);
    skeleton_free(&skel);
    dfn_character_free(a);
    dfn_character_free(b); /* the last reference: the model goes now */
    return ok && same ? 0 : 1;
}
