/* arm64 stand-in for CPython's pyconfig.h, written for omnipolar's arm64 check
 * (scripts/cross_check_arm64.sh); not a copy of CPython's file. Debian's /usr/include/python3.11/
 * pyconfig.h includes <aarch64-linux-gnu/python3.11/pyconfig.h> for an aarch64 compiler; the host
 * has only the x86-64 one, and libpython3.11-dev:arm64 does not install beside the host's OpenCV
 * and Ceres. Both describe Debian's CPython 3.11 on an LP64 little-endian Linux, so this takes
 * the x86-64 file, drops what only x86 has (its inline-assembly switches) and checks with the
 * target compiler every type size the file records. Good for compiling against Python.h, not
 * for building CPython. */
#ifndef OMNIPOLAR_ARM64_PYCONFIG_H
#define OMNIPOLAR_ARM64_PYCONFIG_H

#include "/usr/include/x86_64-linux-gnu/python3.11/pyconfig.h"

#undef HAVE_GCC_ASM_FOR_X64
#undef HAVE_GCC_ASM_FOR_X87

#if !defined(__aarch64__)
#error "this pyconfig.h is for the arm64 check's cross compiler only"
#endif
#if SIZEOF_VOID_P != __SIZEOF_POINTER__ || SIZEOF_LONG != __SIZEOF_LONG__ ||        \
    SIZEOF_SIZE_T != __SIZEOF_SIZE_T__ || SIZEOF_INT != __SIZEOF_INT__ ||           \
    SIZEOF_SHORT != __SIZEOF_SHORT__ || SIZEOF_LONG_LONG != __SIZEOF_LONG_LONG__ || \
    SIZEOF_DOUBLE != __SIZEOF_DOUBLE__ || SIZEOF_FLOAT != __SIZEOF_FLOAT__ ||       \
    SIZEOF_LONG_DOUBLE != __SIZEOF_LONG_DOUBLE__ || SIZEOF_WCHAR_T != __SIZEOF_WCHAR_T__
#error "the host's pyconfig.h type sizes differ from the target's"
#endif
#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__ || defined(WORDS_BIGENDIAN)
#error "the host's pyconfig.h byte order differs from the target's"
#endif

#endif
