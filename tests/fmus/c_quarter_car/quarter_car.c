/* Quarter car physics: Newmark average acceleration (beta = 1/4, gamma = 1/2), inputs at the
 * end of the step, rigid contact as a prescribed wheel DOF or a tyre spring/damper.
 * The road rates follow the rules stated in quarter_car.h. */
#include <math.h>
#include <stddef.h>

#include "quarter_car.h"

const char *qc_check(const QcParams *p)
{
    if (!(p->body_mass > 0.0) || !isfinite(p->body_mass)) return "body mass mb must be > 0";
    if (!(p->wheel_mass >= 0.0) || !isfinite(p->wheel_mass)) return "wheel mass mw must be >= 0";
    if (!(p->susp_stiffness > 0.0) || !isfinite(p->susp_stiffness)) return "suspension stiffness ks must be > 0";
    if (!(p->susp_damping >= 0.0) || !isfinite(p->susp_damping)) return "suspension damping cs must be >= 0";
    if (!(p->tyre_stiffness >= 0.0) || !isfinite(p->tyre_stiffness)) return "tyre stiffness kt must be >= 0";
    if (!(p->tyre_damping >= 0.0) || !isfinite(p->tyre_damping)) return "tyre damping ct must be >= 0";
    if (p->tyre_stiffness == 0.0 && p->tyre_damping != 0.0) return "tyre damping ct needs a tyre spring kt > 0";
    if (!(p->gravity >= 0.0) || !isfinite(p->gravity)) return "gravity g must be >= 0";
    return NULL;
}

double qc_static_force(const QcParams *p)
{
    return (p->body_mass + p->wheel_mass) * p->gravity;
}

void qc_rest(const QcParams *p, double w, QcState *s)
{
    s->zb = w; s->vb = 0.0; s->ab = 0.0;
    s->zw = w; s->vw = 0.0; s->aw = 0.0;
    s->w = w; s->wd = 0.0; s->wdd = 0.0;
    s->w_past[0] = s->w_past[1] = w;
    s->h_past[0] = s->h_past[1] = 0.0;
    s->started = 0;
    s->force = qc_static_force(p);
}

/* Advance the road history to w_new at t + h: rate by the Newmark relation, acceleration by the
 * second derivative at s = 0 of the cubic through (0, w_new), (-h, w), (-h - h1, w-), (-h - h1 - h2, w--):
 * for Lagrange basis L_j = prod_k (s - s_k) / (s_j - s_k), L_j''(0) = -2 sum_{k != j} s_k / prod_{k != j} (s_j - s_k). */
static void advance_road(QcState *s, double h, double w_new)
{
    double nodes[4], values[4], wdd = 0.0;
    int j, k;
    if (!s->started) {
        s->w_past[0] = s->w - h * s->wd;
        s->w_past[1] = s->w - 2.0 * h * s->wd;
        s->h_past[0] = s->h_past[1] = h;
        s->started = 1;
    }
    nodes[0] = 0.0; nodes[1] = -h; nodes[2] = -h - s->h_past[0]; nodes[3] = nodes[2] - s->h_past[1];
    values[0] = w_new; values[1] = s->w; values[2] = s->w_past[0]; values[3] = s->w_past[1];
    for (j = 0; j < 4; j++) {
        double sum = 0.0, prod = 1.0;
        for (k = 0; k < 4; k++) {
            if (k == j) continue;
            sum += nodes[k];
            prod *= nodes[j] - nodes[k];
        }
        wdd += -2.0 * sum / prod * values[j];
    }
    s->w_past[1] = s->w_past[0];
    s->w_past[0] = s->w;
    s->h_past[1] = s->h_past[0];
    s->h_past[0] = h;
    s->wd = 2.0 / h * (w_new - s->w) - s->wd;
    s->wdd = wdd;
    s->w = w_new;
}

/* Newmark end-of-step acceleration and velocity of a DOF whose new displacement is known. */
static void newmark_rates(double h, double q, double qd, double qdd, double q_new,
                          double *qd_new, double *qdd_new)
{
    *qdd_new = 4.0 / (h * h) * (q_new - q) - 4.0 / h * qd - qdd;
    *qd_new = qd + 0.5 * h * (qdd + *qdd_new);
}

/* Rigid contact: the wheel follows the road (with the road's rates); only the body is integrated. */
static void step_rigid(const QcParams *p, QcState *s, double h, double w_new)
{
    const double a0 = 4.0 / (h * h), a1 = 4.0 / h, b0 = 2.0 / h;
    const double m = p->body_mass, k = p->susp_stiffness, c = p->susp_damping;
    double zw, vw, aw, zb, vb, ab, keff, rhs;

    advance_road(s, h, w_new);
    zw = s->w; vw = s->wd; aw = s->wdd;
    keff = a0 * m + b0 * c + k;
    rhs = m * (a0 * s->zb + a1 * s->vb + s->ab) + c * (b0 * s->zb + s->vb) + k * zw + c * vw;
    zb = rhs / keff;
    newmark_rates(h, s->zb, s->vb, s->ab, zb, &vb, &ab);

    s->force = qc_static_force(p) + p->wheel_mass * aw - k * (zb - zw) - c * (vb - vw);
    s->zb = zb; s->vb = vb; s->ab = ab;
    s->zw = zw; s->vw = vw; s->aw = aw;
}

/* Tyre spring/damper: body and wheel are both free; a 2x2 system per step. */
static void step_tyre(const QcParams *p, QcState *s, double h, double w_new)
{
    const double a0 = 4.0 / (h * h), a1 = 4.0 / h, b0 = 2.0 / h;
    const double mb = p->body_mass, mw = p->wheel_mass;
    const double k = p->susp_stiffness, c = p->susp_damping;
    const double kt = p->tyre_stiffness, ct = p->tyre_damping;
    const double k00 = k + b0 * c + a0 * mb, k01 = -k - b0 * c;
    const double k11 = k + kt + b0 * (c + ct) + a0 * mw;
    const double pb = b0 * s->zb + s->vb, pw = b0 * s->zw + s->vw; /* damping history terms */
    const double r0 = mb * (a0 * s->zb + a1 * s->vb + s->ab) + c * (pb - pw);
    double r1, det, zb, zw, vb, ab, vw, aw;

    advance_road(s, h, w_new);
    r1 = kt * s->w + ct * s->wd + mw * (a0 * s->zw + a1 * s->vw + s->aw) - c * pb + (c + ct) * pw;
    det = k00 * k11 - k01 * k01;
    zb = (r0 * k11 - k01 * r1) / det;
    zw = (k00 * r1 - k01 * r0) / det;
    newmark_rates(h, s->zb, s->vb, s->ab, zb, &vb, &ab);
    newmark_rates(h, s->zw, s->vw, s->aw, zw, &vw, &aw);
    s->force = qc_static_force(p) + kt * (s->w - zw) + ct * (s->wd - vw);
    s->zb = zb; s->vb = vb; s->ab = ab;
    s->zw = zw; s->vw = vw; s->aw = aw;
}

void qc_step(const QcParams *p, QcState *s, double h, double w_new)
{
    if (p->tyre_stiffness > 0.0)
        step_tyre(p, s, h, w_new);
    else
        step_rigid(p, s, h, w_new);
}
