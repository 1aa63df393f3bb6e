/* Python's float semantics in C, so that the compiled plant step and the controller's C
 * give the Python models' results bit for bit (it mirrors CPython 3's floatobject.c and
 * mathmodule.c).  Shared by plant/native/ and controller/native/.
 *
 * Compiled with -O2 -fno-builtin -ffp-contract=off (plant/compiled.py and
 * fmi2_native/compiled_model.py CFLAGS): every libm
 * function is called as CPython calls it (no pow(x, 2) -> x*x, no sin+cos -> sincos,
 * no fused multiply-add), and C evaluates a + b + c as (a + b) + c like Python.
 * Python's exceptions become a longjmp to the innermost handler (``Raise``).
 */
#ifndef PYMATH_H
#define PYMATH_H

#include <math.h>
#include <setjmp.h>
#if defined(__GLIBC__) && defined(__x86_64__)
/* exp, pow and log at their first glibc versions, so the compiled code loads with glibc 2.17
 * as the FMUs' other libraries do; glibc 2.29 gave them a new default version that only drops
 * the SVID errno wrapper (the same results: the bit-identity tests against CPython check it) */
__asm__(".symver exp,exp@GLIBC_2.2.5");
__asm__(".symver pow,pow@GLIBC_2.2.5");
__asm__(".symver log,log@GLIBC_2.2.5");
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "py_format.h"     /* py_repr, py_g */

/* what Python would raise */
enum { PY_OK = 0, PY_FLOATING_POINT_ERROR = 1, PY_TOO_MANY_STEPS = 2, PY_STEP_SIZE_UNDERFLOW = 3,
       PY_OVERFLOW_ERROR = 4, PY_VALUE_ERROR = 5, PY_ZERO_DIVISION_ERROR = 6 };

typedef struct {
    jmp_buf *handler;     /* innermost "try" */
    int kind;             /* PY_* of the exception in flight */
    char message[256];
} Raise;

static void py_raise(Raise *r, int kind, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->message, sizeof r->message, fmt, ap);
    va_end(ap);
    r->kind = kind;
    longjmp(*r->handler, 1);
}

/* format(x, spec) for a float, as Python writes it ("nan" has no sign in Python) */
static const char *py_fmt(char *buf, size_t n, const char *spec, double x)
{
    if (isnan(x))
        snprintf(buf, n, "nan");
    else
        snprintf(buf, n, spec, x);
    return buf;
}

/* float ** float (CPython float_pow), for a finite exponent */
static double py_pow(Raise *r, double iv, double iw)
{
    int negate = 0;
    double ix;
    if (iw == 0.0)
        return 1.0;
    if (isnan(iv))
        return iv;
    if (iv == 0.0) {
        if (iw < 0.0)
            py_raise(r, PY_ZERO_DIVISION_ERROR, "0.0 cannot be raised to a negative power");
        /* -0.0 ** odd integer keeps the sign */
        return (signbit(iv) && fmod(fabs(iw), 2.0) == 1.0) ? iv : 0.0;
    }
    if (iv < 0.0) {
        if (iw != floor(iw))
            py_raise(r, PY_VALUE_ERROR, "negative number raised to a fractional power");
        iv = -iv;
        negate = fmod(fabs(iw), 2.0) == 1.0;
    }
    if (iv == 1.0)
        return negate ? -1.0 : 1.0;
    ix = pow(iv, iw);
    if (isinf(ix))
        py_raise(r, PY_OVERFLOW_ERROR, "(34, 'Numerical result out of range')");
    return negate ? -ix : ix;
}

/* math.<f>(x) (CPython math_1): a NaN from a number is a ValueError, an infinity from a
 * finite number an OverflowError where the function can overflow */
static double py_math1(Raise *r, double (*f)(double), double x, int can_overflow)
{
    double y = f(x);
    if (isnan(y) && !isnan(x))
        py_raise(r, PY_VALUE_ERROR, "math domain error");
    if (isinf(y) && isfinite(x))
        py_raise(r, can_overflow ? PY_OVERFLOW_ERROR : PY_VALUE_ERROR,
                 can_overflow ? "math range error" : "math domain error");
    return y;
}

#define py_exp(r, x) py_math1((r), exp, (x), 1)
#define py_cos(r, x) py_math1((r), cos, (x), 0)
#define py_sin(r, x) py_math1((r), sin, (x), 0)
#define py_cosh(r, x) py_math1((r), cosh, (x), 1)
#define py_sinh(r, x) py_math1((r), sinh, (x), 1)
#define py_sqrt(r, x) py_math1((r), sqrt, (x), 0)

/* max(a, b) and min(a, b) of Python: the first argument unless the second compares
 * greater (smaller); NaN and signed zeros come out as in Python */
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_abs(double a) { return __builtin_fabs(a); }

#define PY_PI 3.141592653589793   /* math.pi */

/* round(x) of a float as a whole number (round half to even, as CPython's float.__round__);
 * an infinity or NaN is Python's OverflowError / ValueError */
static inline double py_round(Raise *r, double x)
{
    if (isinf(x))
        py_raise(r, PY_OVERFLOW_ERROR, "cannot convert float infinity to integer");
    if (isnan(x))
        py_raise(r, PY_VALUE_ERROR, "cannot convert float NaN to integer");
    return rint(x);
}

/* math.floor(x) as a whole number, with the errors of round() */
static inline double py_floor(Raise *r, double x)
{
    if (isinf(x))
        py_raise(r, PY_OVERFLOW_ERROR, "cannot convert float infinity to integer");
    if (isnan(x))
        py_raise(r, PY_VALUE_ERROR, "cannot convert float NaN to integer");
    return floor(x);
}


#endif
