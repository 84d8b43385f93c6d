/* A 1 kHz TD-DOB loop in C against a plant of its own: two masses on a spring, each driven by
 * its own motor, with damping the controller does not know, and a step of external force on
 * each (5 N on mass 1 at 1 s, -3 N on mass 2 at 1.5 s). The controller (td-delayed, 2nd-order
 * Q) sees only q and qd; the estimator (momentum observer on the nominal masses) reports the
 * external force it infers, spring included.
 *
 *   two_mass_loop [--trace FILE] [--realtime] [--steps N]
 *
 * --trace writes the parameters and, per sample, every input and output of the library as
 * hex floats (%a), for tests to recompute bit for bit. --realtime paces the loop at 1 kHz on
 * CLOCK_MONOTONIC and reports late wake-ups. --steps runs N samples (default 3000, at least
 * 2600: the check is over t >= 2.5 s). Exit status 0 when both masses settle on their
 * references with the disturbances rejected, 1 otherwise. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "tddob.h"

#define N 2
#define PERIOD 0.001       /* s: the 1 kHz loop */
#define STEPS 3000         /* 3 s by default */
#define SUBSTEPS 10        /* RK4 steps of the plant per period */

/* The plant: m_i qdd_i = tau_i + f_i(t) - b_i qd_i -+ k_c (q_1 - q_2). */
static const double MASS[N] = {1.0, 0.5};        /* kg */
static const double DAMPING[N] = {2.0, 1.0};     /* N s/m */
static const double COUPLING = 20.0;             /* N/m */

static double disturbance(int joint, double t) { /* N */
    if (joint == 0) return t >= 1.0 ? 5.0 : 0.0;
    return t >= 1.5 ? -3.0 : 0.0;
}

/* The reference: a smooth move 0 -> 0.2 m (mass 1) and 0 -> -0.1 m (mass 2) over 0.5 s. */
static void reference(double t, double q[N], double qd[N], double qdd[N]) {
    static const double TO[N] = {0.2, -0.1};
    const double T = 0.5, w = 3.14159265358979323846 / T;
    for (int i = 0; i < N; i++) {
        if (t < T) {
            q[i] = TO[i] * 0.5 * (1.0 - cos(w * t));
            qd[i] = TO[i] * 0.5 * w * sin(w * t);
            qdd[i] = TO[i] * 0.5 * w * w * cos(w * t);
        } else {
            q[i] = TO[i];
            qd[i] = qdd[i] = 0.0;
        }
    }
}

static void derivative(const double x[2 * N], const double tau[N], double t, double dx[2 * N]) {
    double spring = COUPLING * (x[0] - x[1]);
    for (int i = 0; i < N; i++) {
        double f = tau[i] + disturbance(i, t) - DAMPING[i] * x[N + i] + (i == 0 ? -spring : spring);
        dx[i] = x[N + i];
        dx[N + i] = f / MASS[i];
    }
}

/* RK4 over one period with tau held. */
static void plant_step(double x[2 * N], const double tau[N], double t) {
    const double h = PERIOD / SUBSTEPS;
    for (int s = 0; s < SUBSTEPS; s++) {
        double k1[2 * N], k2[2 * N], k3[2 * N], k4[2 * N], y[2 * N];
        double ts = t + s * h;
        derivative(x, tau, ts, k1);
        for (int j = 0; j < 2 * N; j++) y[j] = x[j] + 0.5 * h * k1[j];
        derivative(y, tau, ts + 0.5 * h, k2);
        for (int j = 0; j < 2 * N; j++) y[j] = x[j] + 0.5 * h * k2[j];
        derivative(y, tau, ts + 0.5 * h, k3);
        for (int j = 0; j < 2 * N; j++) y[j] = x[j] + h * k3[j];
        derivative(y, tau, ts + h, k4);
        for (int j = 0; j < 2 * N; j++) x[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    }
}

static int check(tddob_status status, const char *what) {
    if (status != TDDOB_OK) {
        fprintf(stderr, "two_mass_loop: %s: status %d: %s\n", what, (int)status, tddob_last_error());
        return 0;
    }
    return 1;
}

static void trace_values(FILE *f, const char *name, const double *v, int n) {
    fprintf(f, "%s", name);
    for (int i = 0; i < n; i++) fprintf(f, " %a", v[i]);
    fprintf(f, "\n");
}

int main(int argc, char **argv) {
    const char *trace_path = NULL;
    int realtime = 0, steps = STEPS;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--trace") == 0 && i + 1 < argc) trace_path = argv[++i];
        else if (strcmp(argv[i], "--realtime") == 0) realtime = 1;
        else if (strcmp(argv[i], "--steps") == 0 && i + 1 < argc && atoi(argv[i + 1]) >= 2600)
            steps = atoi(argv[++i]);
        else {
            fprintf(stderr, "usage: two_mass_loop [--trace FILE] [--realtime] [--steps N >= 2600]\n");
            return 2;
        }
    }

    /* The law: PD (critically damped at 20 rad/s) + TD-DOB with the nominal masses. */
    const double kp[N] = {400.0, 400.0}, kd[N] = {40.0, 40.0};
    const double limit[N] = {40.0, 40.0};
    tddob_controller_params p = tddob_controller_params_default();
    p.variant = "td-delayed";
    p.joints = N;
    p.kp = kp;
    p.kd = kd;
    p.nominal_inertia = MASS;
    p.torque_limit = limit;
    p.q_filter_order = 2;
    p.q_filter_bandwidth = 300.0;
    p.period = PERIOD;
    tddob_controller *controller = NULL;
    if (!check(tddob_controller_new(&p, &controller), "tddob_controller_new")) return 1;

    /* The estimator: momentum observer on the bare masses (no damping, no spring). */
    const double bandwidth[N] = {50.0, 50.0};
    tddob_estimator_params e = {"momentum", N, MASS, NULL, NULL, bandwidth, NULL, PERIOD};
    tddob_estimator *estimator = NULL;
    if (!check(tddob_estimator_new(&e, &estimator), "tddob_estimator_new")) return 1;

    FILE *trace = NULL;
    if (trace_path) {
        trace = fopen(trace_path, "w");
        if (!trace) {
            perror(trace_path);
            return 1;
        }
        fprintf(trace, "# tddob C ABI trace (written by two_mass_loop.c): parameters, then per sample\n");
        fprintf(trace, "# q qd qdd q_ref qd_ref qdd_ref tau (controller) and q qd tau_prev tau_ext (estimator)\n");
        fprintf(trace, "variant %s\njoints %d\nperiod %a\n", p.variant, N, p.period);
        trace_values(trace, "kp", kp, N);
        trace_values(trace, "kd", kd, N);
        trace_values(trace, "nominal_inertia", MASS, N);
        trace_values(trace, "torque_limit", limit, N);
        fprintf(trace, "q_filter %d %a exact\n", p.q_filter_order, p.q_filter_bandwidth);
        fprintf(trace, "estimator %s\n", e.kind);
        trace_values(trace, "mass", MASS, N);
        trace_values(trace, "bandwidth", bandwidth, N);
    }

    double x[2 * N] = {0.0, 0.0, 0.0, 0.0}; /* q, qd */
    double qd_last[N] = {0.0, 0.0};
    double tau[N] = {0.0, 0.0}, tau_prev[N] = {0.0, 0.0}, tau_ext[N];
    double worst_late = 0.0;
    int late = 0;
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    double settled_error = 0.0, settled_estimate_error = 0.0;

    for (int k = 0; k < steps; k++) {
        double t = k * PERIOD;
        if (realtime) {
            next.tv_nsec += 1000000;
            if (next.tv_nsec >= 1000000000) {
                next.tv_nsec -= 1000000000;
                next.tv_sec += 1;
            }
            clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
            struct timespec now;
            clock_gettime(CLOCK_MONOTONIC, &now);
            double lateness = (now.tv_sec - next.tv_sec) + 1e-9 * (now.tv_nsec - next.tv_nsec);
            if (lateness > worst_late) worst_late = lateness;
            if (lateness > 0.5 * PERIOD) late++;
        }
        /* Sensors: q and qd at t; qdd as the mean acceleration of the last period. */
        double q[N] = {x[0], x[1]}, qd[N] = {x[2], x[3]}, qdd[N];
        for (int i = 0; i < N; i++) qdd[i] = k == 0 ? 0.0 : (qd[i] - qd_last[i]) / PERIOD;
        double q_ref[N], qd_ref[N], qdd_ref[N];
        reference(t, q_ref, qd_ref, qdd_ref);

        if (!check(tddob_estimator_update(estimator, N, q, qd, tau_prev, tau_ext), "update")) return 1;
        if (!check(tddob_controller_step(controller, N, q, qd, qdd, q_ref, qd_ref, qdd_ref, tau), "step"))
            return 1;

        if (trace) {
            fprintf(trace, "sample %d\n", k);
            trace_values(trace, "q", q, N);
            trace_values(trace, "qd", qd, N);
            trace_values(trace, "qdd", qdd, N);
            trace_values(trace, "q_ref", q_ref, N);
            trace_values(trace, "qd_ref", qd_ref, N);
            trace_values(trace, "qdd_ref", qdd_ref, N);
            trace_values(trace, "tau", tau, N);
            trace_values(trace, "tau_prev", tau_prev, N);
            trace_values(trace, "tau_ext", tau_ext, N);
        }
        if (t >= 2.5) { /* both steps on for 1 s: the loop has settled */
            double spring = COUPLING * (q[0] - q[1]);
            double truth[N] = {disturbance(0, t) - spring, disturbance(1, t) + spring};
            for (int i = 0; i < N; i++) {
                settled_error = fmax(settled_error, fabs(q_ref[i] - q[i]));
                /* The estimator's model has no damping: its estimate holds -b*qd too (0 at rest). */
                settled_estimate_error = fmax(settled_estimate_error, fabs(tau_ext[i] - truth[i]));
            }
        }
        for (int i = 0; i < N; i++) {
            qd_last[i] = qd[i];
            tau_prev[i] = tau[i];
        }
        plant_step(x, tau, t);
    }
    if (trace) fclose(trace);

    tddob_joint_command last[N];
    if (!check(tddob_controller_last(controller, N, last), "last")) return 1;
    printf("two_mass_loop: %d samples at %.0f Hz (%s), tddob %s\n", steps, 1.0 / PERIOD,
           realtime ? "paced on CLOCK_MONOTONIC" : "as fast as it runs", tddob_version());
    printf("  after both force steps: max |e| = %.3e m, max |tau_ext^ - f_ext| = %.3e N\n",
           settled_error, settled_estimate_error);
    printf("  last d^ = [%.4f, %.4f] N, tau = [%.4f, %.4f] N\n", last[0].disturbance_estimate,
           last[1].disturbance_estimate, last[0].torque, last[1].torque);
    if (realtime) printf("  late wake-ups (> T/2): %d, worst %.1f us\n", late, worst_late * 1e6);
    tddob_controller_free(controller);
    tddob_estimator_free(estimator);
    /* Settled within 0.1 mm of the reference, and the estimate within 0.05 N of the force. */
    return settled_error < 1e-4 && settled_estimate_error < 5e-2 ? 0 : 1;
}
