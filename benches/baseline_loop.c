/* Plain C baselines of experiment 3a (docs/method.md §5): the paper's continuous-time
 * closed loop, fixed-step RK4 at 1 ms over 40 s, with the weights in the
 * state, u evaluated in every stage, projection of the rates and put-back
 * after every step. Two ways to evaluate the Gaussians, one source:
 *
 * - default: one exp() per basis function (27 + 27 + 9 + 9 per evaluation), as a
 *   researcher writes it first;
 * - -DFACTORED: what a competent C programmer writes for a tensor grid. A Gaussian
 *   of a sum of squares is the product of per-axis Gaussians, so each evaluation
 *   takes 3 exp() per axis (q1, q2 shared by both joints' networks, then qd1, qd2:
 *   12 in all) and multiplies them.
 * - -DFACTORED -DONE_EXP: the same with one exp() per axis (4 in all). The centres
 *   are equally spaced (c_j = c_1 + (j - 1) h) and the grid is normalised, so any
 *   common factor of an axis cancels: exp(-a (x - c_j)^2) is proportional to
 *   1, w e^(a h^2), w^2 with w = exp(-2 a h |x - c_1|), in the order that puts 1 at the
 *   nearer end (nnadapt's evaluation, docs/method.md §2).
 *
 * Build: gcc -O2 -o baseline_loop baseline_loop.c -lm
 *        gcc -O3 -march=native -DFACTORED -DONE_EXP -o baseline_factored baseline_loop.c -lm
 *        (benches/e2e.py builds these, the one-exp-per-RBF loop at -O3 -march=native and
 *        the 3-exp-per-axis loop too)
 * Run:   ./baseline_loop REPS OUT.bin   -> prints the median run time in
 *        seconds; OUT.bin holds q1, q2 at every step (float64, row-major). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define NF 27
#define NG 9
#define NX (4 + 2 * NF + 2 * NG) /* q1 q2 qd1 qd2 | thf1 thf2 | thg1 thg2 */
#define DT 1e-3
#define NSTEP 40000

static const double L1 = 1, L2 = 1, M1 = 1, M2 = 1, GRAV = 9.81;
static const double KP = 16, KD = 8, P21 = 3.125, P22 = 6.640625;
static const double GAMMA_F = 0.01, GAMMA_G = 0.001, F_MAX = 20, G_MIN = 0.5, G_MAX = 2.5;
static double CP[3], CV[3], AP, AV; /* centres, 1/(2 sigma^2) */

#ifdef ONE_EXP
static double BP, BV, EP, EV; /* 2 a h and exp(a h^2) per axis kind */

/* e[j] proportional to exp(-a (x - c[j])^2) for three equally spaced centres: one exp(). */
static inline void axis3(double x, double c1, double b, double e1, double *e) {
    double u = x - c1, w = exp(-b * fabs(u)), mid = w * e1, far = w * w;
    if (u >= 0) { e[0] = far; e[1] = mid; e[2] = 1; } else { e[0] = 1; e[1] = mid; e[2] = far; }
}
#endif

static void reference(double t, double *qr, double *qdr, double *qddr) {
    const double ph[2] = {0.0, M_PI / 2};
    for (int i = 0; i < 2; i++) {
        qr[i] = sin(t + ph[i]) + sin(2 * t + ph[i]);
        qdr[i] = cos(t + ph[i]) + 2 * cos(2 * t + ph[i]);
        qddr[i] = -sin(t + ph[i]) - 4 * sin(2 * t + ph[i]);
    }
}

static void rhs(double t, const double *x, double *dx) {
    const double *q = x, *qd = x + 2;
    double qr[2], qdr[2], qddr[2], u[2];
    reference(t, qr, qdr, qddr);
#ifdef FACTORED
    double e1[3], e2[3];
#ifdef ONE_EXP
    axis3(q[0], CP[1], BP, EP, e1);
    axis3(q[1], CP[1], BP, EP, e2);
#else
    for (int a = 0; a < 3; a++) {
        e1[a] = exp(-AP * (q[0] - CP[a]) * (q[0] - CP[a]));
        e2[a] = exp(-AP * (q[1] - CP[a]) * (q[1] - CP[a]));
    }
#endif
#endif
    for (int i = 0; i < 2; i++) {
        const double *thf = x + 4 + i * NF, *thg = x + 4 + 2 * NF + i * NG;
        double phi[NF], psi[NG], sf = 0, sg = 0;
#ifdef FACTORED
        double ev[3];
#ifdef ONE_EXP
        axis3(qd[i], CV[1], BV, EV, ev);
#else
        for (int c = 0; c < 3; c++) ev[c] = exp(-AV * (qd[i] - CV[c]) * (qd[i] - CV[c]));
#endif
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                double g = e1[a] * e2[b];
                for (int c = 0; c < 3; c++) {
                    double v = g * ev[c];
                    phi[(a * 3 + b) * 3 + c] = v;
                    sf += v;
                }
                psi[a * 3 + b] = g;
                sg += g;
            }
#else
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                double r2 = AP * ((q[0] - CP[a]) * (q[0] - CP[a]) + (q[1] - CP[b]) * (q[1] - CP[b]));
                for (int c = 0; c < 3; c++) {
                    double v = exp(-(r2 + AV * (qd[i] - CV[c]) * (qd[i] - CV[c])));
                    phi[(a * 3 + b) * 3 + c] = v;
                    sf += v;
                }
                psi[a * 3 + b] = exp(-r2);
                sg += psi[a * 3 + b];
            }
#endif
        double fh = 0, gh = 0, nf2 = 0, ng2 = 0;
        for (int k = 0; k < NF; k++) { phi[k] /= sf; fh += thf[k] * phi[k]; nf2 += thf[k] * thf[k]; }
        for (int k = 0; k < NG; k++) { psi[k] /= sg; gh += thg[k] * psi[k]; ng2 += thg[k] * thg[k]; }
        double e1 = qr[i] - q[i], e2 = qdr[i] - qd[i];
        u[i] = (-fh + qddr[i] + KP * e1 + KD * e2) / gh;
        double s = P21 * e1 + P22 * e2, cf = -GAMMA_F * s, cg = -GAMMA_G * s * u[i];
        double *yf = dx + 4 + i * NF, *yg = dx + 4 + 2 * NF + i * NG;
        for (int k = 0; k < NF; k++) yf[k] = cf * phi[k];
        for (int k = 0; k < NG; k++) yg[k] = cg * psi[k];
        /* projection (10), (11), (13) */
        double ty = cf * fh;
        if (nf2 >= F_MAX * F_MAX * (1 - 1e-12) && ty > 0) for (int k = 0; k < NF; k++) yf[k] -= ty / nf2 * thf[k];
        ty = cg * gh;
        if (ng2 >= G_MAX * G_MAX * (1 - 1e-12) && ty > 0) for (int k = 0; k < NG; k++) yg[k] -= ty / ng2 * thg[k];
        for (int k = 0; k < NG; k++) if (thg[k] <= G_MIN && yg[k] < 0) yg[k] = 0;
    }
    /* plant: M qdd = u - c - g */
    double d = q[0] - q[1], cd = cos(d), sd = sin(d);
    double m11 = (M1 + M2) * L1 * L1, m12 = M2 * L1 * L2 * cd, m22 = M2 * L2 * L2;
    double b1 = M2 * L1 * L2 * sd * qd[1] * qd[1] - (M1 + M2) * GRAV * L1 * sin(q[0]);
    double b2 = -M2 * L1 * L2 * sd * qd[0] * qd[0] - M2 * GRAV * L2 * sin(q[1]);
    double r1 = u[0] - b1, r2 = u[1] - b2, det = m11 * m22 - m12 * m12;
    dx[0] = qd[0];
    dx[1] = qd[1];
    dx[2] = (m22 * r1 - m12 * r2) / det;
    dx[3] = (m11 * r2 - m12 * r1) / det;
}

static void put_back(double *x) {
    for (int i = 0; i < 2; i++) {
        double *thf = x + 4 + i * NF, *thg = x + 4 + 2 * NF + i * NG, n2 = 0;
        for (int k = 0; k < NF; k++) n2 += thf[k] * thf[k];
        if (n2 > F_MAX * F_MAX) { double c = F_MAX / sqrt(n2); for (int k = 0; k < NF; k++) thf[k] *= c; }
        n2 = 0;
        for (int k = 0; k < NG; k++) { if (thg[k] < G_MIN) thg[k] = G_MIN; n2 += thg[k] * thg[k]; }
        if (n2 > G_MAX * G_MAX) { /* theta_k = max(g_min, c theta_k), bisection on c */
            double lo = 0, hi = 1;
            for (int it = 0; it < 80; it++) {
                double c = 0.5 * (lo + hi), s = 0;
                for (int k = 0; k < NG; k++) { double v = fmax(G_MIN, c * thg[k]); s += v * v; }
                if (s > G_MAX * G_MAX) hi = c; else lo = c;
            }
            for (int k = 0; k < NG; k++) thg[k] = fmax(G_MIN, lo * thg[k]);
        }
    }
}

static void simulate(double *out) {
    double x[NX], k1[NX], k2[NX], k3[NX], k4[NX], tmp[NX];
    memset(x, 0, sizeof x);
    x[0] = 0.5; x[1] = -0.5; x[2] = 2.0; x[3] = 1.0;
    for (int k = 4 + 2 * NF; k < NX; k++) x[k] = 0.5;
    for (int n = 0; n <= NSTEP; n++) {
        out[2 * n] = x[0];
        out[2 * n + 1] = x[1];
        if (n == NSTEP) break;
        double t = n * DT;
        rhs(t, x, k1);
        for (int j = 0; j < NX; j++) tmp[j] = x[j] + 0.5 * DT * k1[j];
        rhs(t + 0.5 * DT, tmp, k2);
        for (int j = 0; j < NX; j++) tmp[j] = x[j] + 0.5 * DT * k2[j];
        rhs(t + 0.5 * DT, tmp, k3);
        for (int j = 0; j < NX; j++) tmp[j] = x[j] + DT * k3[j];
        rhs(t + DT, tmp, k4);
        for (int j = 0; j < NX; j++) x[j] += DT / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
        put_back(x);
    }
}

static int cmp(const void *a, const void *b) { double d = *(const double *)a - *(const double *)b; return (d > 0) - (d < 0); }

int main(int argc, char **argv) {
    int reps = argc > 1 ? atoi(argv[1]) : 5;
    const char *path = argc > 2 ? argv[2] : NULL;
    for (int k = 0; k < 3; k++) {
        CP[k] = -M_PI + (k + 0.5) * 2 * M_PI / 3;
        CV[k] = -2 * M_PI + (k + 0.5) * 4 * M_PI / 3;
    }
    double sp = 2 * M_PI / 3, sv = 4 * M_PI / 3;
    AP = 1 / (2 * sp * sp);
    AV = 1 / (2 * sv * sv);
#ifdef ONE_EXP
    BP = 2 * AP * sp; /* the spacing equals the width on the paper's grids */
    BV = 2 * AV * sv;
    EP = exp(AP * sp * sp);
    EV = exp(AV * sv * sv);
#endif
    double *out = malloc(sizeof(double) * 2 * (NSTEP + 1)), times[64];
    if (reps < 1 || reps > 64) reps = 5;
    for (int r = 0; r < reps; r++) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        simulate(out);
        clock_gettime(CLOCK_MONOTONIC, &b);
        times[r] = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    }
    qsort(times, reps, sizeof(double), cmp);
    if (path) {
        FILE *f = fopen(path, "wb");
        if (!f || fwrite(out, sizeof(double), 2 * (NSTEP + 1), f) != 2 * (NSTEP + 1)) { perror(path); return 1; }
        fclose(f);
    }
    printf("%.9f\n", times[reps / 2]);
    free(out);
    return 0;
}
