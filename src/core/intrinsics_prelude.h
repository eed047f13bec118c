// Force-included before every translation unit compiled by GCC (CMakeLists.txt: -include).
//
// GCC 12's AVX-512 and AVX intrinsics headers give their "undefined" vectors a value by
// initialising them with themselves (`__m256d __Y = __Y;`). Once Eigen's packet code is inlined
// into ours under -march=native, -Wuninitialized and -Wmaybe-uninitialized report those lines
// thousands of times (GCC bug 105593; GCC 13 puts these pragmas in its own headers). A diagnostic
// is decided by the pragmas in force where it is located, and these are located inside the
// intrinsics headers: silencing both warnings around their first inclusion silences them there
// alone. Our own code keeps both warnings.
#pragma once

#if defined(__GNUC__) && !defined(__clang__) && (defined(__x86_64__) || defined(__i386__))
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#endif
