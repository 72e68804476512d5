// header_check.cpp: include/dfn.h must compile as C++17 (-Wall -Wextra -Werror -pedantic);
// scripts/check-ffi.sh compiles this file with -fsyntax-only.
#include "dfn.h"

#include <cstddef>
#include <type_traits>

static_assert(sizeof(dfn_transform) == 28, "dfn_transform is 7 floats");
static_assert(offsetof(dfn_transform, translation) == 16, "rotation, then translation");
static_assert(sizeof(dfn_status) == 4, "dfn_status is 32 bits");
static_assert(DFN_OK == 0, "DFN_OK is 0");
static_assert(DFN_ABI_VERSION ==
                  DFN_VERSION_MAJOR * 1000000 + DFN_VERSION_MINOR * 1000 + DFN_VERSION_PATCH,
              "ABI version formula");
static_assert(std::is_same<decltype(&dfn_character_advance),
                           dfn_status (*)(dfn_character *, double, uint32_t *)>::value,
              "C linkage, C types");
static_assert(std::is_standard_layout<dfn_character_options>::value, "a plain C struct");
static_assert(DFN_MAX_PREFIX_FRAMES == 65536, "the priming limit");
static_assert(sizeof(dfn_control) == 24, "dfn_control is 6 words, no padding");
static_assert(offsetof(dfn_control, velocity) == 8 && offsetof(dfn_control, turn) == 20,
              "style, has_velocity, velocity, has_turn, turn");
static_assert(sizeof(dfn_steering) == 16, "kind, xz, speed");
static_assert(DFN_STYLE_NONE == -1 && DFN_STEERING_OFF == 0, "the defaults");
static_assert(std::is_same<decltype(&dfn_character_steer_toward),
                           dfn_status (*)(dfn_character *, float, float, float)>::value,
              "C linkage, C types");

// A tiny RAII wrapper, as a C++ engine would write one.
struct Character {
    dfn_character *c = nullptr;
    Character(const dfn_model *m, size_t seed_state, uint64_t seed) {
        dfn_character_options o;
        if (dfn_character_options_default(&o) != DFN_OK) return;
        o.seed_state_index = seed_state;
        o.rng_seed = seed;
        if (dfn_character_new(m, &o, &c) != DFN_OK) c = nullptr;
    }
    ~Character() { dfn_character_free(c); }
    Character(const Character &) = delete;
    Character &operator=(const Character &) = delete;
    bool advance(double dt) {
        uint32_t ran = 0;
        return dfn_character_advance(c, dt, &ran) == DFN_OK;
    }
};

int check_header(const dfn_model *m) {
    Character a(m, 0, 1);
    return a.advance(1.0 / 60.0) ? 0 : 1;
}
