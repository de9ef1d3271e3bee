/* eomotion export, single precision: DAQP's math in float. Forced into DAQP's sources
 * (-include, with -fsingle-precision-constant) by the export's CMake when the export is
 * single precision: DAQP calls sqrt, fabs and fmax and writes its tolerances as double
 * constants, so a float QP would be computed partly in double, which a single-precision FPU
 * (the Cortex-M4F's) does in software, some hundred instructions each. With this header and
 * that flag it is float throughout (docs/export.md: the emulated M4's instructions).
 */
#ifndef EOMOTION_SINGLE_H
#define EOMOTION_SINGLE_H

#include <math.h>

#define sqrt(x) sqrtf(x)
#define fabs(x) fabsf(x)
#define fmax(a, b) fmaxf(a, b)

#endif
