/* The paper's two-link arm with the uncertainties of experiment 3b, written
 * in C, under the controller of a scenario file (scenarios/paper/3b.toml by
 * default) through the nnadapt C ABI: a digital controller at a control
 * period h (5 ms by default), torque held, the plant integrated by RK4 in
 * 1-ms substeps. This is the simulator's `sim.loop = "sampled"`, so the
 * trajectory matches `nnadapt run 3b.toml --set sim.loop="sampled" --set
 * sim.control_period=0.005` to rounding.
 *
 *   cc -O2 -Iinclude examples/c/simulate.c target/release/libnnadapt.a -lm -lpthread -ldl -o simulate
 *   ./simulate [scenario.toml] [h] [trajectory.csv]
 *
 * Prints the final tracking error; with a third argument writes
 * t,q1,q2,qd1,qd2,u1,u2 at every control period. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "nnadapt.h"
#include "read_file.h"

/* docs/method.md §1.1: absolute angles from the upward vertical, point masses. */
static const double L1 = 1.0, L2 = 1.0, M1 = 1.0, M2 = 1.0, G = 9.81;

static double sign0(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

/* q'' = M^-1 (u - c - g - tau_c - tau_d) with 3b's terms: viscous [2, 1.2],
 * position sine [1 sin 3q1, 0.5 sin 2q2], Coulomb [0.2, 0.1]. */
static void dynamics(const double x[4], const double u[2], double dx[4]) {
    const double q1 = x[0], q2 = x[1], v1 = x[2], v2 = x[3];
    const double k = M2 * L1 * L2, sd = sin(q1 - q2), cd = cos(q1 - q2);
    const double m11 = (M1 + M2) * L1 * L1, m12 = k * cd, m22 = M2 * L2 * L2;
    double b1 = k * sd * v2 * v2 - (M1 + M2) * G * L1 * sin(q1);
    double b2 = -k * sd * v1 * v1 - M2 * G * L2 * sin(q2);
    b1 += 2.0 * v1 + 1.0 * sin(3.0 * q1) + 0.2 * sign0(v1);
    b2 += 1.2 * v2 + 0.5 * sin(2.0 * q2) + 0.1 * sign0(v2);
    const double r1 = u[0] - b1, r2 = u[1] - b2, det = m11 * m22 - m12 * m12;
    dx[0] = v1;
    dx[1] = v2;
    dx[2] = (m22 * r1 - m12 * r2) / det;
    dx[3] = (m11 * r2 - m12 * r1) / det;
}

static void rk4(double x[4], const double u[2], double h) {
    double k1[4], k2[4], k3[4], k4[4], y[4];
    dynamics(x, u, k1);
    for (int j = 0; j < 4; j++) y[j] = x[j] + 0.5 * h * k1[j];
    dynamics(y, u, k2);
    for (int j = 0; j < 4; j++) y[j] = x[j] + 0.5 * h * k2[j];
    dynamics(y, u, k3);
    for (int j = 0; j < 4; j++) y[j] = x[j] + h * k3[j];
    dynamics(y, u, k4);
    for (int j = 0; j < 4; j++) x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
}

/* q_r1 = sin t + sin 2t, q_r2 = cos t + cos 2t and their derivatives. */
static void reference(double t, double q[2], double qd[2], double qdd[2]) {
    q[0] = sin(t) + sin(2 * t);
    q[1] = cos(t) + cos(2 * t);
    qd[0] = cos(t) + 2 * cos(2 * t);
    qd[1] = -sin(t) - 2 * sin(2 * t);
    qdd[0] = -sin(t) - 4 * sin(2 * t);
    qdd[1] = -cos(t) - 4 * cos(2 * t);
}

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "scenarios/paper/3b.toml";
    const double h = argc > 2 ? atof(argv[2]) : 0.005, dt = 0.001, horizon = 40.0;
    char *text = read_file(path);
    if (!text) { fprintf(stderr, "simulate: cannot read %s\n", path); return 2; }
    char err[512];
    nnadapt_controller *c = NULL;
    int s = nnadapt_controller_from_toml(text, &c, err, sizeof err);
    free(text);
    if (s != NNADAPT_OK) { fprintf(stderr, "simulate: %s: %s\n", path, err); return 2; }
    FILE *out = argc > 3 ? fopen(argv[3], "w") : NULL;
    if (argc > 3 && !out) { fprintf(stderr, "simulate: cannot write %s\n", argv[3]); return 2; }

    double x[4] = {0.5, -0.5, 2.0, 1.0}; /* q1, q2, qd1, qd2: x(0) of Sec. 5 */
    double qr[2], qdr[2], qddr[2], u[2];
    const int substeps = (int)lround(h / dt), periods = (int)ceil(horizon / h - 1e-9);
    for (int k = 0; k <= periods; k++) {
        const double t = k * h;
        reference(t, qr, qdr, qddr);
        s = nnadapt_controller_step(c, t, x, x + 2, qr, qdr, qddr, h, u);
        if (s != NNADAPT_OK) { fprintf(stderr, "simulate: step at t = %g: %s\n", t, nnadapt_status_message(s)); return 1; }
        if (out) fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, x[0], x[1], x[2], x[3], u[0], u[1]);
        if (k == periods) break;
        for (int j = 0; j < substeps; j++) rk4(x, u, dt);
    }
    printf("%s under %s at h = %g s: final error e = [%.6g, %.6g] rad\n", path, nnadapt_controller_kind(c), h, qr[0] - x[0], qr[1] - x[1]);
    if (out) fclose(out);
    nnadapt_controller_free(c);
    return 0;
}
