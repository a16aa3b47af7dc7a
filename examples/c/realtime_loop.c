/* A 1 kHz control loop on an absolute schedule (clock_nanosleep with
 * TIMER_ABSTIME; SCHED_FIFO when permitted), with the controller of a
 * scenario file driving a simulated arm (the paper's, nominal), reporting
 * the step's latency and the loop's wake-up jitter as p50/p99/p99.9/max.
 *
 *   cc -O2 -Iinclude examples/c/realtime_loop.c target/release/libnnadapt.a -lm -lpthread -ldl -o realtime_loop
 *   ./realtime_loop [scenario.toml] [seconds] [period_us]
 *
 * period_us = 0 runs the steps back to back (no sleeping: the step's latency
 * with warm caches, for benchmarks); the default is 1000 (1 kHz).
 *
 * Where the calls go in a real driver (ros2_control's read/update/write):
 * read() fills q, qd from the encoders; update() calls nnadapt_controller_step;
 * write() sends tau to the drives. Construction and free happen outside the loop. */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "nnadapt.h"
#include "read_file.h"

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void report(const char *what, double *v, long n) {
    qsort(v, (size_t)n, sizeof *v, cmp);
    printf("%-22s p50 %8.0f ns  p99 %8.0f ns  p99.9 %8.0f ns  max %8.0f ns  (%ld samples)\n", what, v[n / 2],
           v[(long)(0.99 * (n - 1))], v[(long)(0.999 * (n - 1))], v[n - 1], n);
}

/* The nominal two-link arm (docs/method.md §1.1), one explicit Euler step per period: a stand-in for the robot. */
static void arm(double q[2], double qd[2], const double u[2], double h) {
    const double sd = sin(q[0] - q[1]), cd = cos(q[0] - q[1]);
    const double b1 = sd * qd[1] * qd[1] - 2 * 9.81 * sin(q[0]), b2 = -sd * qd[0] * qd[0] - 9.81 * sin(q[1]);
    const double r1 = u[0] - b1, r2 = u[1] - b2, det = 2.0 - cd * cd;
    const double a1 = (r1 - cd * r2) / det, a2 = (2.0 * r2 - cd * r1) / det;
    q[0] += h * qd[0]; q[1] += h * qd[1];
    qd[0] += h * a1; qd[1] += h * a2;
}

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "scenarios/paper/3a.toml";
    const double seconds = argc > 2 ? atof(argv[2]) : 60.0;
    const long period_ns = argc > 3 ? atol(argv[3]) * 1000 : 1000000;
    const int sleeping = period_ns > 0;
    const long n = sleeping ? (long)(seconds * 1e9 / period_ns) : (long)(seconds * 1e6);
    char *text = read_file(path), err[512];
    if (!text) { fprintf(stderr, "realtime_loop: cannot read %s\n", path); return 2; }
    nnadapt_controller *c = NULL;
    if (nnadapt_controller_from_toml(text, &c, err, sizeof err) != NNADAPT_OK) { fprintf(stderr, "realtime_loop: %s: %s\n", path, err); return 2; }
    free(text);

    struct sched_param sp = {.sched_priority = 80};
    const int fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
    const int locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    double *lat = malloc((size_t)n * sizeof *lat), *jit = malloc((size_t)n * sizeof *jit);
    if (!lat || !jit) { fprintf(stderr, "realtime_loop: out of memory\n"); return 2; }

    double q[2] = {0.5, -0.5}, qd[2] = {2.0, 1.0}, tau[2] = {0, 0};
    const double h = sleeping ? period_ns * 1e-9 : 1e-3;
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    long failures = 0;
    for (long k = 0; k < n; k++) {
        if (sleeping) {
            next.tv_nsec += period_ns;
            while (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {}
            jit[k] = now_ns() - (next.tv_sec * 1e9 + next.tv_nsec);
        }
        const double t = k * h;
        const double qr[2] = {sin(t) + sin(2 * t), cos(t) + cos(2 * t)};
        const double qdr[2] = {cos(t) + 2 * cos(2 * t), -sin(t) - 2 * sin(2 * t)};
        const double qddr[2] = {-sin(t) - 4 * sin(2 * t), -cos(t) - 4 * cos(2 * t)};
        const double t0 = now_ns();
        if (nnadapt_controller_step(c, t, q, qd, qr, qdr, qddr, h, tau) != NNADAPT_OK) failures++;
        lat[k] = now_ns() - t0;
        arm(q, qd, tau, h);
    }
    if (sleeping)
        printf("%s (%s): %ld periods of %ld us; SCHED_FIFO %s, memory %s; %ld failed steps\n", path, nnadapt_controller_kind(c), n,
               period_ns / 1000, fifo ? "on" : "not permitted", locked ? "locked" : "not locked", failures);
    else
        printf("%s (%s): %ld steps back to back; SCHED_FIFO %s; %ld failed steps\n", path, nnadapt_controller_kind(c), n,
               fifo ? "on" : "not permitted", failures);
    report("step latency", lat, n);
    if (sleeping) report("wake-up jitter", jit, n);
    free(lat);
    free(jit);
    nnadapt_controller_free(c);
    return failures != 0;
}
