/*
 * threads.c: the C API's thread rules (docs/c-api.md, "Threading") exercised with pthreads.
 * One dfn_model is shared by every thread; CHARS characters are ticked TICKS times each,
 * first all on the main thread, then spread over THREADS threads that hand the characters on
 * to each other every ROUND ticks (a character moves between threads, one thread at a time).
 * Each character's stream of world positions must hash the same both ways. The threads also
 * create their characters from the shared model at the same time.
 *
 *   threads MODEL.dfn [TICKS]
 *
 * TICKS (default 600) is rounded up to a multiple of ROUND (25).
 * Prints one line per character and "threads: same streams" on success (exit 0). Run by
 * scripts/check-ffi.sh, also under AddressSanitizer + UndefinedBehaviorSanitizer and under
 * valgrind's helgrind (docs/reliability.md, "Threads").
 *
 * Build (Linux, static library; see docs/c-api.md):
 *   cargo build -p dfn-ffi --release
 *   cc -std=c99 -Wall -Wextra -Werror -pthread -Iinclude examples/c/threads.c \
 *      target/release/libdfn.a -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc -o threads
 */
#include "dfn.h"

#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHARS 8
#define THREADS 4
#define ROUND 25
#define MAX_JOINTS 256

static const struct dfn_model *g_model;
static size_t g_joints;

static void die(const char *call, dfn_status status) {
    char msg[DFN_ERROR_MESSAGE_MAX];
    size_t n = 0;
    dfn_last_error_message(msg, sizeof msg, &n);
    fprintf(stderr, "threads: %s failed with %s: %s\n", call, dfn_status_name(status), msg);
    exit(1);
}

#define CHECK(call)                                                                            \
    do {                                                                                       \
        dfn_status s_ = (call);                                                                \
        if (s_ != DFN_OK) die(#call, s_);                                                      \
    } while (0)

/* FNV-1a 64 over the bytes of `n` floats. */
static uint64_t fnv(uint64_t h, const float *v, size_t n) {
    const unsigned char *b = (const unsigned char *)v;
    for (size_t i = 0; i < n * sizeof(float); i++) {
        h ^= b[i];
        h *= 0x100000001b3ull;
    }
    return h;
}

struct stream {
    struct dfn_character *c;
    uint64_t hash;
};

static void create(struct stream *s, int i) {
    struct dfn_character_options o;
    CHECK(dfn_character_options_default(&o));
    o.rng_seed = 100 + (uint64_t)i;
    o.seed_state_index = (size_t)i % 2;
    CHECK(dfn_character_new(g_model, &o, &s->c));
    s->hash = 0xcbf29ce484222325ull;
}

static void run(struct stream *s, int ticks) {
    float xyz[3 * MAX_JOINTS];
    for (int t = 0; t < ticks; t++) {
        CHECK(dfn_character_tick(s->c));
        CHECK(dfn_character_world_positions(s->c, xyz, g_joints));
        s->hash = fnv(s->hash, xyz, 3 * g_joints);
    }
}

struct job {
    struct stream *streams;
    int thread;
    int round; /* -1: create this thread's characters */
};

/* Thread `thread` owns the characters i with (i + round) % THREADS == thread this round. */
static void *work(void *arg) {
    struct job *j = arg;
    for (int i = 0; i < CHARS; i++) {
        int r = j->round < 0 ? 0 : j->round;
        if ((i + r) % THREADS != j->thread) continue;
        if (j->round < 0)
            create(&j->streams[i], i);
        else
            run(&j->streams[i], ROUND);
    }
    return NULL;
}

static void on_threads(struct stream *streams, int round) {
    pthread_t t[THREADS];
    struct job jobs[THREADS];
    for (int k = 0; k < THREADS; k++) {
        jobs[k] = (struct job){streams, k, round};
        if (pthread_create(&t[k], NULL, work, &jobs[k]) != 0) {
            fprintf(stderr, "threads: pthread_create failed\n");
            exit(1);
        }
    }
    for (int k = 0; k < THREADS; k++) pthread_join(t[k], NULL);
}

int main(int argc, char **argv) {
    if (argc != 2 && argc != 3) {
        fprintf(stderr, "usage: threads MODEL.dfn [TICKS]\n");
        return 2;
    }
    int rounds = argc == 3 ? (atoi(argv[2]) + ROUND - 1) / ROUND : 600 / ROUND;
    if (rounds < 1) rounds = 1;
    struct dfn_model *model = NULL;
    CHECK(dfn_model_load_file(argv[1], &model));
    g_model = model;
    CHECK(dfn_model_joint_count(g_model, &g_joints));
    if (g_joints > MAX_JOINTS) {
        fprintf(stderr, "threads: %zu joints, more than %d\n", g_joints, MAX_JOINTS);
        return 1;
    }

    struct stream alone[CHARS], shared[CHARS];
    for (int i = 0; i < CHARS; i++) {
        create(&alone[i], i);
        run(&alone[i], rounds * ROUND);
    }
    on_threads(shared, -1);
    for (int r = 0; r < rounds; r++) on_threads(shared, r);

    int same = 1;
    for (int i = 0; i < CHARS; i++) {
        int ok = alone[i].hash == shared[i].hash;
        printf("character %d: one thread %016llx, %d threads %016llx: %s\n", i,
               (unsigned long long)alone[i].hash, THREADS, (unsigned long long)shared[i].hash,
               ok ? "same" : "DIFFERENT");
        same &= ok;
        dfn_character_free(alone[i].c);
        dfn_character_free(shared[i].c);
    }
    dfn_model_free(model);
    if (!same) {
        fprintf(stderr, "threads: the streams differ\n");
        return 1;
    }
    printf("threads: same streams\n");
    return 0;
}
