/* A PD law as an nnadapt controller plugin: u = K_p (q_r - q) + K_d (qd_r - qd),
 * the built-in `pd` without gravity compensation (include/nnadapt_plugin.h).
 *
 * Build:  cc -O2 -shared -fPIC -I include examples/plugin/pd_plugin.c -o libpd_plugin.so
 * Use:    [controller]
 *         kind = "plugin"
 *         library = "libpd_plugin.so"
 *         options = "kp=16 kd=8"
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "nnadapt_plugin.h"

struct nnadapt_plugin {
    size_t nq;
    double kp, kd;
};

uint32_t nnadapt_plugin_abi(void) { return NNADAPT_PLUGIN_ABI; }

/* options: "kp=<value> kd=<value>" in any order; 16 and 8 (the paper's gains) by default. */
nnadapt_plugin *nnadapt_plugin_create(const char *options, size_t nq, char *err, size_t err_len) {
    nnadapt_plugin *p = malloc(sizeof *p);
    if (!p) {
        snprintf(err, err_len, "out of memory");
        return NULL;
    }
    p->nq = nq;
    p->kp = 16.0;
    p->kd = 8.0;
    const char *s = options;
    while (s && *s) {
        while (*s == ' ') s++;
        if (!*s) break;
        double v;
        int n = 0;
        if (sscanf(s, "kp=%lf%n", &v, &n) == 1 && n > 0) {
            p->kp = v;
        } else if (sscanf(s, "kd=%lf%n", &v, &n) == 1 && n > 0) {
            p->kd = v;
        } else {
            snprintf(err, err_len, "unknown option at \"%s\" (expected kp=<value> kd=<value>)", s);
            free(p);
            return NULL;
        }
        s += n;
    }
    return p;
}

size_t nnadapt_plugin_state_len(const nnadapt_plugin *p) {
    (void)p;
    return 0;
}

void nnadapt_plugin_initial_state(const nnadapt_plugin *p, double *state) {
    (void)p;
    (void)state;
}

int32_t nnadapt_plugin_compute(nnadapt_plugin *p, double t, const double *q, const double *qd, const double *q_ref,
                               const double *qd_ref, const double *qdd_ref, const double *state, double *u,
                               double *rate) {
    (void)t, (void)qdd_ref, (void)state, (void)rate;
    for (size_t i = 0; i < p->nq; i++) u[i] = p->kp * (q_ref[i] - q[i]) + p->kd * (qd_ref[i] - qd[i]);
    return NNADAPT_PLUGIN_OK;
}

void nnadapt_plugin_free(nnadapt_plugin *p) { free(p); }
