/* arm64 stand-in for GLib's glibconfig.h, written for omnipolar's arm64 check
 * (scripts/cross_check_arm64.sh); not a copy of GLib's file. The host has only the x86-64
 * glibconfig.h (/usr/lib/x86_64-linux-gnu/glib-2.0/include), and Debian's libglib2.0-dev:arm64 does
 * not install beside the host's OpenCV and Ceres. What glibconfig.h records is the ABI of an LP64
 * little-endian Linux (type sizes, printf formats, byte order, the generic Linux poll and socket
 * constants), which aarch64 Linux shares with x86-64: so this includes the host's file and checks,
 * with the target compiler, every fact in it that could differ. */
#ifndef OMNIPOLAR_ARM64_GLIBCONFIG_H
#define OMNIPOLAR_ARM64_GLIBCONFIG_H

#include "/usr/lib/x86_64-linux-gnu/glib-2.0/include/glibconfig.h"

#if !defined(__aarch64__)
#error "this glibconfig.h is for the arm64 check's cross compiler only"
#endif
#if GLIB_SIZEOF_VOID_P != __SIZEOF_POINTER__ || GLIB_SIZEOF_LONG != __SIZEOF_LONG__ || \
    GLIB_SIZEOF_SIZE_T != __SIZEOF_SIZE_T__ || GLIB_SIZEOF_SSIZE_T != __SIZEOF_SIZE_T__
#error "the host's glibconfig.h type sizes differ from the target's"
#endif
#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__ /* the host file says G_LITTLE_ENDIAN */
#error "the host's glibconfig.h byte order differs from the target's"
#endif
#if __SIZEOF_INT__ != 4 || __SIZEOF_SHORT__ != 2 || __SIZEOF_LONG_LONG__ != 8
#error "glibconfig.h's gint16/gint32/gint64 formats assume short 2, int 4 and long long 8 bytes"
#endif

#endif
