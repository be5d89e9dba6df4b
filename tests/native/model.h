/*
 * model.h - equations of the native test FMUs, shared by fmi2.c and fmi3.c.
 *
 * Exactly one KIND_* macro selects the model (set by build.py with -D).
 * All variables are doubles held in r[], indexed by value reference.
 * Value references (stable; vr 0 is the time, declared only in FMI 3 as the
 * independent variable):
 *
 *   kind           1          2           3          4          5
 *   source         y (out)    amplitude   frequency  offset
 *   gain           u (in)     y (out)     k          c
 *   integrator     u (in)     x (out)     x0
 *   discard        u (in)     y (out)     k          c          t_discard
 *   nan            u (in)     y (out)     k          c          t_nan
 *   me_integrator  u (in)     x (out)     der(x)     a          x0
 *
 * Threshold times (t_discard, t_nan) are compared with a tolerance of
 * EPS_T*(1+|t|) so that accumulated communication points (0.1+0.1+...) hit them.
 */
#ifndef NATIVE_MODEL_H
#define NATIVE_MODEL_H

#include <math.h>

#define VR_TIME 0
#define TWO_PI 6.283185307179586476925286766559
#define EPS_T 1e-10

static inline int reached(double t, double threshold) { return t >= threshold - EPS_T * (1.0 + fabs(threshold)); }

#if defined(KIND_SOURCE)
enum { VR_Y = 1, VR_AMP, VR_FREQ, VR_OFF, NR };
static void model_defaults(double *r) { r[VR_AMP] = 1.0; r[VR_FREQ] = 1.0; r[VR_OFF] = 0.0; }
static int model_is_input(int vr) { (void)vr; return 0; }
static int model_is_parameter(int vr) { return vr >= VR_AMP && vr <= VR_OFF; }
static void model_update(double *r, int initialized)
{
    (void)initialized;
    r[VR_Y] = r[VR_AMP] * sin(TWO_PI * r[VR_FREQ] * r[VR_TIME]) + r[VR_OFF];
}
static int model_step(double *r, double t, double h) { (void)r; (void)t; (void)h; return 0; }

#elif defined(KIND_GAIN) || defined(KIND_DISCARD) || defined(KIND_NAN)
enum { VR_U = 1, VR_Y, VR_K, VR_C, VR_T_EVENT };
#if defined(KIND_GAIN)
#define NR VR_T_EVENT
#else
#define NR (VR_T_EVENT + 1)
#endif
static void model_defaults(double *r)
{
    r[VR_K] = 1.0;
    r[VR_C] = 0.0;
#if !defined(KIND_GAIN)
    r[VR_T_EVENT] = 0.5;
#endif
}
static int model_is_input(int vr) { return vr == VR_U; }
static int model_is_parameter(int vr) { return vr >= VR_K && vr < NR; }
static void model_update(double *r, int initialized)
{
    (void)initialized;
    r[VR_Y] = r[VR_K] * r[VR_U] + r[VR_C];
#if defined(KIND_NAN)
    if (reached(r[VR_TIME], r[VR_T_EVENT])) r[VR_Y] = NAN;
#endif
}
/* returns 1 to request a discard of the step starting at t */
static int model_step(double *r, double t, double h)
{
    (void)r; (void)t; (void)h;
#if defined(KIND_DISCARD)
    if (reached(t, r[VR_T_EVENT])) return 1;
#endif
    return 0;
}

#elif defined(KIND_INTEGRATOR)
enum { VR_U = 1, VR_X, VR_X0, NR };
static void model_defaults(double *r) { r[VR_X0] = 0.0; }
static int model_is_input(int vr) { return vr == VR_U; }
static int model_is_parameter(int vr) { return vr == VR_X0; }
static void model_update(double *r, int initialized) { if (!initialized) r[VR_X] = r[VR_X0]; }
static int model_step(double *r, double t, double h) { (void)t; r[VR_X] += r[VR_U] * h; return 0; }

#elif defined(KIND_ME_INTEGRATOR)
#define MODEL_EXCHANGE 1
enum { VR_U = 1, VR_X, VR_DER_X, VR_A, VR_X0, NR };
static void model_defaults(double *r) { r[VR_A] = 1.0; r[VR_X0] = 1.0; }
static int model_is_input(int vr) { return vr == VR_U; }
static int model_is_parameter(int vr) { return vr == VR_A || vr == VR_X0; }
static void model_update(double *r, int initialized)
{
    if (!initialized) r[VR_X] = r[VR_X0];
    r[VR_DER_X] = -r[VR_A] * r[VR_X] + r[VR_U];
}

#else
#error "define one of KIND_SOURCE, KIND_GAIN, KIND_INTEGRATOR, KIND_DISCARD, KIND_NAN, KIND_ME_INTEGRATOR"
#endif

#endif
