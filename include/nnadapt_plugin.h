/* nnadapt_plugin.h: the C interface of a compiled controller plugin.
 *
 * A plugin is a shared library exporting the six functions below. nnadapt
 * loads it for `[controller] kind = "plugin"`, `library = "libmine.so"`,
 * `options = "..."`, and runs it in the same closed loop as its own
 * controllers (continuous and sampled loops, batches, studies on Dask
 * workers). The control law is u = kappa(t, q, qd, q_ref, qd_ref, qdd_ref; x)
 * with an optional adaptive state x whose rate the plugin returns; nnadapt
 * integrates x (RK4 in the continuous loop, one Euler step per control
 * period in the sampled loop), so compute must not change it.
 *
 * Threads: one handle is used by one loop at a time (nnadapt creates one per
 * run); different handles may be used from different threads at once.
 * Example: examples/plugin/pd_plugin.c (a PD law, compared with nnadapt's pd in a test).
 */
#ifndef NNADAPT_PLUGIN_H
#define NNADAPT_PLUGIN_H

#include <stddef.h>
#include <stdint.h>

#define NNADAPT_PLUGIN_ABI 1u

/* Status codes of nnadapt_plugin_compute. */
#define NNADAPT_PLUGIN_OK 0
#define NNADAPT_PLUGIN_ERR 1 /* the law is undefined here; nnadapt stops the run and reports it */

typedef struct nnadapt_plugin nnadapt_plugin; /* the plugin's own, opaque to nnadapt */

#ifdef __cplusplus
extern "C" {
#endif

/* NNADAPT_PLUGIN_ABI: nnadapt refuses a library built for another version of this header. */
uint32_t nnadapt_plugin_abi(void);

/* A controller for nq joints from the scenario's `options` text (NUL-terminated, may be "").
 * On error returns NULL and writes a NUL-terminated message of at most err_len bytes to err. */
nnadapt_plugin *nnadapt_plugin_create(const char *options, size_t nq, char *err, size_t err_len);

/* Length of the adaptive state (0: none). */
size_t nnadapt_plugin_state_len(const nnadapt_plugin *p);

/* Writes the initial adaptive state (state_len values). */
void nnadapt_plugin_initial_state(const nnadapt_plugin *p, double *state);

/* Writes u (nq values) and the state's rate (state_len values) from the measured q, qd,
 * the reference q_ref, qd_ref, qdd_ref (nq values each) and the state. Real-time safe. */
int32_t nnadapt_plugin_compute(nnadapt_plugin *p, double t, const double *q, const double *qd, const double *q_ref,
                               const double *qd_ref, const double *qdd_ref, const double *state, double *u,
                               double *rate);

void nnadapt_plugin_free(nnadapt_plugin *p);

#ifdef __cplusplus
}
#endif

#endif /* NNADAPT_PLUGIN_H */
