/* Tests of the C ABI, compiled and run by tests/test_capi.py:
 *   test_capi SCENARIO.toml...   (one scenario per controller kind)
 * For each scenario: 10,000 steps allocate nothing (malloc, calloc, realloc
 * and posix_memalign are interposed and counted); get/set_state round-trips;
 * every error status is reached; err is always NUL-terminated and never
 * written past err_len. Prints "N passed, M failed". */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "nnadapt.h"
#include "../../examples/c/read_file.h"

/* --- counting allocator (glibc's own entry points underneath) --- */
extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);
extern void __libc_free(void *);
static volatile long n_allocs;
static volatile int counting;
void *malloc(size_t n) { if (counting) n_allocs++; return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { if (counting) n_allocs++; return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { if (counting) n_allocs++; return __libc_realloc(p, n); }
void free(void *p) { __libc_free(p); }
int posix_memalign(void **p, size_t align, size_t n) {
    if (counting) n_allocs++;
    *p = __libc_memalign(align, n);
    return *p ? 0 : 12;
}
void *aligned_alloc(size_t align, size_t n) { if (counting) n_allocs++; return __libc_memalign(align, n); }

static int passed, failed;
#define CHECK(cond, ...) do { if (cond) passed++; else { failed++; printf("FAIL %s:%d: ", __FILE__, __LINE__); printf(__VA_ARGS__); printf("\n"); } } while (0)

static void test_scenario(const char *path) {
    char *text = read_file(path);
    CHECK(text != NULL, "cannot read %s", path);
    if (!text) return;
    char err[256];
    nnadapt_controller *c = NULL;
    int s = nnadapt_controller_from_toml(text, &c, err, sizeof err);
    free(text);
    CHECK(s == NNADAPT_OK && c != NULL && err[0] == 0, "%s: from_toml %d: %s", path, s, err);
    if (!c) return;
    const char *kind = nnadapt_controller_kind(c);
    CHECK(nnadapt_controller_nq(c) == 2, "%s: nq", kind);
    size_t n = nnadapt_controller_state_len(c);
    double q[2] = {0.5, -0.5}, qd[2] = {2.0, 1.0}, zero[2] = {0, 0}, tau[2];
    double *state = malloc((n ? n : 1) * sizeof(double)), *again = malloc((n ? n : 1) * sizeof(double));

    /* Zero allocations in 10,000 steps along a motion (after a warm-up). */
    long bad_status = 0;
    for (int pass = 0; pass < 2; pass++) {
        if (pass == 1) { n_allocs = 0; counting = 1; }
        for (int k = 0; k < (pass ? 10000 : 100); k++) {
            double t = k * 1e-3, r[2] = {sin(t), cos(t)}, rd[2] = {cos(t), -sin(t)}, rdd[2] = {-sin(t), -cos(t)};
            if (nnadapt_controller_step(c, t, q, qd, r, rd, rdd, 1e-3, tau) != NNADAPT_OK) bad_status++;
            q[0] += 1e-3 * qd[0]; q[1] += 1e-3 * qd[1];
            qd[0] += 1e-3 * (r[0] - q[0]); qd[1] += 1e-3 * (r[1] - q[1]);
        }
        counting = 0;
    }
    CHECK(bad_status == 0, "%s: %ld steps failed", kind, bad_status);
    CHECK(n_allocs == 0, "%s: %ld allocations in 10,000 steps", kind, n_allocs);

    /* State: get, reset, set back, and the same torque as before the reset. */
    CHECK(nnadapt_controller_get_state(c, state, n) == NNADAPT_OK, "%s: get_state", kind);
    double before[2], after[2];
    CHECK(nnadapt_controller_step(c, 0.0, q, qd, zero, zero, zero, 0.0, before) == NNADAPT_OK, "%s: dt = 0 step", kind);
    CHECK(nnadapt_controller_reset(c) == NNADAPT_OK, "%s: reset", kind);
    CHECK(nnadapt_controller_set_state(c, state, n) == NNADAPT_OK, "%s: set_state", kind);
    CHECK(nnadapt_controller_get_state(c, again, n) == NNADAPT_OK && (n == 0 || memcmp(state, again, n * sizeof(double)) == 0), "%s: state round trip", kind);
    CHECK(nnadapt_controller_step(c, 0.0, q, qd, zero, zero, zero, 0.0, after) == NNADAPT_OK && before[0] == after[0] && before[1] == after[1], "%s: torque after set_state", kind);

    /* Every error status of the step and the state calls. */
    CHECK(nnadapt_controller_step(NULL, 0, q, qd, zero, zero, zero, 1e-3, tau) == NNADAPT_ERR_NULL, "%s: NULL handle", kind);
    CHECK(nnadapt_controller_step(c, 0, NULL, qd, zero, zero, zero, 1e-3, tau) == NNADAPT_ERR_NULL, "%s: NULL q", kind);
    CHECK(nnadapt_controller_step(c, 0, q, qd, zero, zero, zero, 1e-3, NULL) == NNADAPT_ERR_NULL, "%s: NULL tau", kind);
    double nanq[2] = {NAN, 0.0}, infr[2] = {0.0, INFINITY};
    nnadapt_controller_get_state(c, state, n);
    tau[0] = 123.0;
    tau[1] = -456.0;
    CHECK(nnadapt_controller_step(c, 0, nanq, qd, zero, zero, zero, 1e-3, tau) == NNADAPT_ERR_NONFINITE_INPUT, "%s: NaN q", kind);
    CHECK(tau[0] == 123.0 && tau[1] == -456.0, "%s: a failed step wrote tau", kind);
    CHECK(nnadapt_controller_step(c, 0, q, qd, zero, zero, infr, 1e-3, tau) == NNADAPT_ERR_NONFINITE_INPUT, "%s: inf qdd_ref", kind);
    CHECK(nnadapt_controller_step(c, 0, q, qd, zero, zero, zero, NAN, tau) == NNADAPT_ERR_NONFINITE_INPUT, "%s: NaN dt", kind);
    CHECK(nnadapt_controller_step(c, 0, q, qd, zero, zero, zero, -1e-3, tau) == NNADAPT_ERR_NONFINITE_INPUT, "%s: dt < 0", kind);
    nnadapt_controller_get_state(c, again, n);
    CHECK(n == 0 || memcmp(state, again, n * sizeof(double)) == 0, "%s: a failed step changed the state", kind);
    CHECK(tau[0] == 123.0 && tau[1] == -456.0, "%s: a failed step wrote tau", kind);
    CHECK(nnadapt_controller_get_state(c, state, n + 1) == NNADAPT_ERR_LENGTH, "%s: get_state wrong len", kind);
    CHECK(nnadapt_controller_set_state(c, state, n + 1) == NNADAPT_ERR_LENGTH, "%s: set_state wrong len", kind);
    if (n > 0) {
        CHECK(nnadapt_controller_get_state(c, NULL, n) == NNADAPT_ERR_NULL, "%s: get_state NULL", kind);
        state[0] = NAN;
        CHECK(nnadapt_controller_set_state(c, state, n) == NNADAPT_ERR_NONFINITE_INPUT, "%s: set_state NaN", kind);
    }
    CHECK(nnadapt_controller_reset(NULL) == NNADAPT_ERR_NULL, "reset NULL");
    free(state);
    free(again);
    nnadapt_controller_free(c);
}

static void test_construction(void) {
    char err[256];
    nnadapt_controller *c = (nnadapt_controller *)0x1;
    int s = nnadapt_controller_from_toml("[controller]\nkind = \"pid\"\n", &c, err, sizeof err);
    CHECK(s == NNADAPT_ERR_CONFIG && c == NULL, "bad kind: %d", s);
    CHECK(strstr(err, "controller.kind: unknown value \"pid\"") != NULL, "message: %s", err);
    /* The counter itself works: building a controller allocates, and is seen. */
    n_allocs = 0;
    counting = 1;
    s = nnadapt_controller_from_toml("[sim]\nhorizon = 1.0\n", &c, err, sizeof err);
    counting = 0;
    CHECK(s == NNADAPT_OK && n_allocs > 0, "the allocation counter saw %ld allocations in from_toml", n_allocs);
    nnadapt_controller_free(c);
    s = nnadapt_controller_from_toml("[sim\n", &c, err, sizeof err);
    CHECK(s == NNADAPT_ERR_CONFIG && strstr(err, "TOML syntax error at line 1") != NULL, "syntax: %d %s", s, err);
    s = nnadapt_controller_from_toml("[controller]\ng_min = 3.0\n", &c, err, sizeof err);
    CHECK(s == NNADAPT_ERR_CONFIG && strstr(err, "controller.g_min") != NULL, "invariant: %s", err);
    /* Truncation: the message is cut to err_len - 1 bytes and NUL-terminated; nothing past err_len. */
    char small[16];
    memset(small, 'X', sizeof small);
    s = nnadapt_controller_from_toml("[controller]\nkind = \"pid\"\n", &c, small, 8);
    CHECK(s == NNADAPT_ERR_CONFIG && strlen(small) == 7 && small[8] == 'X', "truncation: %d '%s'", s, small);
    CHECK(nnadapt_controller_from_toml(NULL, &c, err, sizeof err) == NNADAPT_ERR_NULL && c == NULL, "NULL text");
    CHECK(strstr(err, "NULL") != NULL, "NULL text message: %s", err);
    CHECK(nnadapt_controller_from_toml("", NULL, err, sizeof err) == NNADAPT_ERR_NULL, "NULL out");
    CHECK(nnadapt_controller_from_toml("[controller]\nkind = \"pid\"\n", &c, NULL, 0) == NNADAPT_ERR_CONFIG, "NULL err");
    CHECK(nnadapt_controller_nq(NULL) == 0 && nnadapt_controller_state_len(NULL) == 0, "NULL queries");
    nnadapt_controller_free(NULL);
    for (int code = 0; code < 256; code++) {
        const char *m = nnadapt_status_message(code);
        if (!(m != NULL && strlen(m) > 0)) { CHECK(0, "status %d has no message", code); break; }
    }
    CHECK(strcmp(nnadapt_status_message(NNADAPT_OK), "ok") == 0, "ok message");
    CHECK(strcmp(nnadapt_status_message(NNADAPT_ERR_LENGTH), nnadapt_status_message(NNADAPT_ERR_NULL)) != 0, "distinct messages");
}

/* The statuses that need a particular controller: a torque that overflows, a law undefined at the state. */
static void test_result_statuses(void) {
    char err[256];
    nnadapt_controller *c = NULL;
    double zero[2] = {0, 0}, tau[2];
    CHECK(nnadapt_controller_from_toml("[controller]\nkind = \"pd\"\n", &c, err, sizeof err) == NNADAPT_OK, "pd: %s", err);
    double far[2] = {-1e308, 0.0}, ref[2] = {1e308, 0.0};
    /* k_p (q_r - q) overflows to inf from finite inputs; tau keeps its values. */
    tau[0] = tau[1] = 7.0;
    CHECK(nnadapt_controller_step(c, 0, far, zero, ref, zero, zero, 1e-3, tau) == NNADAPT_ERR_NONFINITE_RESULT, "pd overflow");
    CHECK(tau[0] == 7.0 && tau[1] == 7.0, "pd overflow wrote tau");
    nnadapt_controller_free(c);
    /* Plain Gaussians far from every centre: psi underflows to 0, so g_hat = 0 and law (8) is undefined. */
    CHECK(nnadapt_controller_from_toml("[controller.rbf]\nnormalized = false\n", &c, err, sizeof err) == NNADAPT_OK, "nn: %s", err);
    size_t n = nnadapt_controller_state_len(c);
    double *before = malloc(n * sizeof(double)), *after = malloc(n * sizeof(double));
    nnadapt_controller_get_state(c, before, n);
    double q[2] = {1e3, -1e3};
    CHECK(nnadapt_controller_step(c, 0, q, zero, zero, zero, zero, 1e-3, tau) == NNADAPT_ERR_CONTROLLER, "g_hat = 0");
    CHECK(tau[0] == 7.0 && tau[1] == 7.0, "g_hat = 0 wrote tau");
    nnadapt_controller_get_state(c, after, n);
    CHECK(memcmp(before, after, n * sizeof(double)) == 0, "a failed step changed the state");
    CHECK(strstr(nnadapt_status_message(NNADAPT_ERR_CONTROLLER), "g_hat") != NULL, "message of CONTROLLER");
    free(before);
    free(after);
    nnadapt_controller_free(c);
}

int main(int argc, char **argv) {
    test_construction();
    test_result_statuses();
    for (int i = 1; i < argc; i++) test_scenario(argv[i]);
    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
