/* Quarter car (one axle) integrated by Newmark average acceleration, as specified in
 * docs/interface.md "Vehicle discretisation" and implemented by our pythonfmu vehicle
 * (fmus/vehicle/vbi_vehicle). Plain C, no FMI: fmi2_slave.c wraps it.
 *
 * The road sequence under the wheel is handled as fmus/vehicle/vbi_vehicle/road.py does:
 * rate w'+ = 2/h (w+ - w) - w' (the Newmark relation), acceleration w'' by the second-order
 * backward difference of the last four road displacements (the Newmark acceleration relation
 * drifts without bound on a prescribed sequence), the history before t0 extended linearly
 * backwards with the initial rate at the first step size. A rigid wheel follows the road with
 * these rates; with a tyre the wheel is a free Newmark DOF.
 *
 * Displacements are upward positive and measured from static equilibrium on a flat rigid road;
 * the contact force is the total compressive force of the wheel on the road (newtons here). */
#ifndef QUARTER_CAR_H
#define QUARTER_CAR_H

typedef struct {
    double body_mass;      /* kg, > 0 */
    double wheel_mass;     /* kg, >= 0 */
    double susp_stiffness; /* N/m, > 0 */
    double susp_damping;   /* N s/m, >= 0 */
    double tyre_stiffness; /* N/m, 0 = rigid wheel-road contact */
    double tyre_damping;   /* N s/m, used with a tyre spring */
    double gravity;        /* m/s^2 */
} QcParams;

typedef struct {
    double zb, vb, ab; /* body displacement, velocity, acceleration */
    double zw, vw, aw; /* wheel displacement, velocity, acceleration */
    double w, wd, wdd; /* road displacement under the wheel, its rate and acceleration */
    double w_past[2];  /* road displacement at t_{n-1}, t_{n-2} */
    double h_past[2];  /* t_n - t_{n-1}, t_{n-1} - t_{n-2} */
    int started;       /* 0 until the first step has extended the history backwards */
    double force;      /* total compressive contact force, N */
} QcState;

/* NULL if the parameters describe a valid quarter car, else the reason. */
const char *qc_check(const QcParams *p);

/* Static axle load F_s = k delta + m_w g = (m_b + m_w) g. */
double qc_static_force(const QcParams *p);

/* Static equilibrium on a road displaced by w: every displacement w, rates zero, force F_s. */
void qc_rest(const QcParams *p, double w, QcState *s);

/* Advance one step of size h; w_new is the road displacement at the end of the step. */
void qc_step(const QcParams *p, QcState *s, double h, double w_new);

#endif
