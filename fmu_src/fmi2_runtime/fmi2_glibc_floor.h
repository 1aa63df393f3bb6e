/* Bind the dl* functions to their first glibc versions, so that the FMU's libraries load
 * with glibc 2.17 (RHEL 7/8, Ubuntu 20.04) as well as with 2.34 and later, where they
 * moved into libc and got the default version GLIBC_2.34.  Linked with -ldl (kept needed):
 * an old glibc finds them in libdl.so.2, a new one in libc.so.6 under the old version.
 * tests/test_runtime_python.py checks every versioned symbol of the built libraries. */
#ifndef FMI2_GLIBC_FLOOR_H
#define FMI2_GLIBC_FLOOR_H
#if defined(__GLIBC__) && defined(__x86_64__)
__asm__(".symver dlopen,dlopen@GLIBC_2.2.5");
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
__asm__(".symver dlclose,dlclose@GLIBC_2.2.5");
__asm__(".symver dlerror,dlerror@GLIBC_2.2.5");
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");
#endif
#endif
