/* Python's formats of a float in C: repr() and format(x, '.<prec>g'), with '.' for the
 * decimal point whatever the host's locale, so that the C FMUs' messages read as the Python
 * FMUs' do.  Shared by the models' C (through pymath.h) and the FMI layer. */
#ifndef NM_PY_FORMAT_H
#define NM_PY_FORMAT_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PY_FORMAT_LENGTH 48   /* enough for any repr() or '.17g' of a double */

/* the decimal point '.', whatever the host's locale (LC_NUMERIC) */
static inline void py_point(char *s)
{
    for (; *s; s++)
        if (!((*s >= '0' && *s <= '9') || *s == '-' || *s == '+' || *s == 'e' || *s == 'E'
              || *s == 'n' || *s == 'a' || *s == 'i' || *s == 'f'))
            *s = '.';
}

/* Python's format(x, '.<prec>g') */
static inline const char *py_g(double x, int prec, char out[PY_FORMAT_LENGTH])
{
    if (isnan(x)) return strcpy(out, "nan");
    snprintf(out, PY_FORMAT_LENGTH, "%.*g", prec, x);
    py_point(out);
    return out;
}

/* Python's repr(float): the shortest digits that read back as x; exponential notation
 * when the decimal point lies more than 16 places right of the first digit or 4 left */
static inline const char *py_repr(double x, char out[PY_FORMAT_LENGTH])
{
    char buf[48], digits[24];
    int p, nd = 0, e, decpt, i;
    const char *s;
    char *o = out;
    if (isnan(x)) return strcpy(out, "nan");
    if (isinf(x)) return strcpy(out, x > 0 ? "inf" : "-inf");
    if (x == 0.0) return strcpy(out, signbit(x) ? "-0.0" : "0.0");
    for (p = 1; p <= 17; p++) {
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        py_point(buf);
        if (strtod(buf, NULL) == x) break;
    }
    s = buf;
    if (*s == '-') *o++ = *s++;
    for (; *s && *s != 'e'; s++)
        if (*s >= '0' && *s <= '9' && nd < 20) digits[nd++] = *s;
    e = *s ? atoi(s + 1) : 0;
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    decpt = e + 1;
    if (decpt <= -4 || decpt > 16) {
        *o++ = digits[0];
        if (nd > 1) {
            *o++ = '.';
            for (i = 1; i < nd; i++) *o++ = digits[i];
        }
        snprintf(o, 8, "e%c%02d", e < 0 ? '-' : '+', e < 0 ? -e : e);
        return out;
    }
    if (decpt <= 0) {
        *o++ = '0', *o++ = '.';
        for (i = 0; i < -decpt; i++) *o++ = '0';
        for (i = 0; i < nd; i++) *o++ = digits[i];
    } else if (decpt >= nd) {
        for (i = 0; i < nd; i++) *o++ = digits[i];
        for (i = nd; i < decpt; i++) *o++ = '0';
        *o++ = '.', *o++ = '0';
    } else {
        for (i = 0; i < decpt; i++) *o++ = digits[i];
        *o++ = '.';
        for (i = decpt; i < nd; i++) *o++ = digits[i];
    }
    *o = '\0';
    return out;
}

#endif
