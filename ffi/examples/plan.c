/*
 * plan.c: one DRCC-MPC control step through the C API, in both capacity configurations.
 *
 * The scenario is firmware/scenario's: the robot at (-4, 0) heading for (4, 0), three
 * pedestrians walking at constant velocity with isotropic covariance 0.02*tau (tau the time
 * ahead), the default configuration, the generator seeded with 42, a fresh controller. For each
 * configuration the example prints the plan's bits in the format of the Rust firmware checks
 * (control_bits, scalar_bits, plan_hash: FNV-1a over the f32 bits of every planned input and
 * position), which scripts/check-ffi.sh compares with the Rust API's.
 *
 * Portable C11 with no library calls: the platform provides example_write (text output) and
 * example_step_begin / example_step_end (around each step, for timing); see host.c and
 * m4/startup.c. Compile with -ffp-contract=off so that the compiler does not fuse the few float
 * operations below into FMAs (the Rust side never does).
 */
#include <stddef.h>
#include <stdint.h>

#include "drcc.h"

/* Platform hooks. */
void example_write(const char *s);
void example_step_begin(void);
void example_step_end(void);
int drcc_example(void);

/* One storage for both configurations, in .bss: the paper configuration needs the most. */
_Static_assert(DRCC_SMALL_STORAGE_SIZE <= DRCC_PAPER_STORAGE_SIZE, "storage reused for both");
_Static_assert(DRCC_SMALL_STORAGE_ALIGN <= DRCC_PAPER_STORAGE_ALIGN, "storage reused for both");
static _Alignas(DRCC_PAPER_STORAGE_ALIGN) uint8_t storage[DRCC_PAPER_STORAGE_SIZE];

/* The longest horizon of the two configurations. */
#define MAX_HORIZON 40

/* Pedestrians: position at t = 0 and velocity (firmware/scenario's CROWD). */
static const float CROWD[3][4] = {
    {0.0f, 0.05f, 0.0f, 0.0f},
    {2.0f, 2.0f, 0.0f, -0.8f},
    {-1.0f, -2.5f, 0.3f, 1.0f},
};

static uint32_t bits(float f) {
    union {
        float f;
        uint32_t u;
    } b = {.f = f};
    return b.u;
}

/* "0x" and `digits` lowercase hex digits of v, then a NUL; returns the end. */
static char *hex(char *out, uint64_t v, int digits) {
    *out++ = '0';
    *out++ = 'x';
    for (int i = digits - 1; i >= 0; i--) {
        *out++ = "0123456789abcdef"[(v >> (4 * i)) & 0xF];
    }
    *out = '\0';
    return out;
}

static char *text(char *out, const char *s) {
    while (*s) {
        *out++ = *s++;
    }
    *out = '\0';
    return out;
}

static uint64_t fnv1a(uint64_t h, uint32_t word) {
    for (int i = 0; i < 4; i++) {
        h ^= (word >> (8 * i)) & 0xFF;
        h *= 0x00000100000001B3ull;
    }
    return h;
}

/* Prints the error of the last call on ctrl (or of an init that returned status). */
static void report_error(const char *what, DrccController *ctrl, DrccStatus status) {
    char msg[DRCC_MESSAGE_CAPACITY + 1];
    drcc_last_error_message(ctrl, msg, sizeof msg);
    example_write(what);
    example_write(": ");
    example_write(drcc_status_str(status));
    example_write(": ");
    example_write(msg);
    example_write("\n");
}

/* The scenario on one configuration; returns 0 if the plan is feasible. */
static int run(const char *name, int paper) {
    DrccController *ctrl = NULL;
    DrccConfig config;
    drcc_config_default(&config);
    DrccStatus st = paper ? drcc_paper_init(storage, sizeof storage, &config, &ctrl)
                          : drcc_small_init(storage, sizeof storage, &config, &ctrl);
    if (st != DRCC_OK) {
        report_error("init", (DrccController *)(void *)storage, st);
        return 1;
    }
    drcc_seed(ctrl, 42);
    drcc_reset(ctrl);

    /* Each pedestrian's moments at the controller's K steps of 0.1 s. */
    size_t k_steps = drcc_horizon(ctrl);
    DrccMoments steps[MAX_HORIZON];
    for (uint32_t i = 0; i < 3; i++) {
        for (size_t k = 0; k < k_steps; k++) {
            float tau = (float)(k + 1) * 0.1f;
            steps[k].mean.x = CROWD[i][0] + CROWD[i][2] * tau;
            steps[k].mean.y = CROWD[i][1] + CROWD[i][3] * tau;
            steps[k].cov.xx = 0.02f * tau;
            steps[k].cov.xy = 0.0f;
            steps[k].cov.yy = 0.02f * tau;
        }
        st = drcc_push_moments(ctrl, i, steps, k_steps);
        if (st != DRCC_OK) {
            report_error("drcc_push_moments", ctrl, st);
            return 1;
        }
    }

    /* One control step. */
    DrccVec2 robot = {-4.0f, 0.0f}, goal = {4.0f, 0.0f};
    DrccPlanSummary plan;
    example_step_begin();
    st = drcc_step(ctrl, robot, 0.0f, goal, &plan);
    example_step_end();
    if (st != DRCC_OK) {
        report_error("drcc_step", ctrl, st);
        return 1;
    }
    DrccVec2 inputs[MAX_HORIZON], positions[MAX_HORIZON];
    if (drcc_plan_inputs(ctrl, inputs, k_steps) != DRCC_OK ||
        drcc_plan_positions(ctrl, positions, k_steps) != DRCC_OK) {
        report_error("drcc_plan_inputs", ctrl, drcc_last_status(ctrl));
        return 1;
    }
    uint64_t h = 0xCBF29CE484222325ull;
    for (size_t k = 0; k < k_steps; k++) {
        h = fnv1a(h, bits(inputs[k].x));
        h = fnv1a(h, bits(inputs[k].y));
        h = fnv1a(h, bits(positions[k].x));
        h = fnv1a(h, bits(positions[k].y));
    }

    char line[128], *p;
    p = text(line, "config = ");
    p = text(p, name);
    text(p, plan.status == DRCC_PLAN_FEASIBLE ? "\nstatus = Feasible\n" : "\nstatus = NoFeasibleSample\n");
    example_write(line);
    p = text(line, "control_bits = ");
    p = hex(p, bits(plan.control.x), 8);
    p = text(p, " ");
    p = hex(p, bits(plan.control.y), 8);
    text(p, "\n");
    example_write(line);
    p = text(line, "scalar_bits = ");
    p = hex(p, bits(plan.cost), 8);
    p = text(p, " ");
    p = hex(p, bits(plan.max_risk), 8);
    p = text(p, " ");
    p = hex(p, bits(plan.risk_score), 8);
    text(p, "\n");
    example_write(line);
    p = text(line, "plan_hash = ");
    p = hex(p, h, 16);
    text(p, "\n");
    example_write(line);

    /* Errors are values: a NaN in a forecast is rejected with the core's message. */
    union {
        uint32_t u;
        float f;
    } nan = {.u = 0x7FC00000u};
    steps[0].mean.x = nan.f;
    st = drcc_push_moments(ctrl, 7, steps, k_steps);
    report_error("rejected as expected", ctrl, st);
    int ok = st == DRCC_ERR_NON_FINITE_FORECAST && plan.status == DRCC_PLAN_FEASIBLE &&
             plan.max_risk <= 0.0f;
    drcc_release(ctrl);
    return ok ? 0 : 1;
}

int drcc_example(void) {
    int failed = run("paper", 1);
    failed |= run("small", 0);
    example_write(failed ? "result = FAIL\n" : "result = PASS\n");
    return failed;
}
