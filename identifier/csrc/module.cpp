// Python module stub of the native solver library (identifier/_native*.so).
//
// The kernels are plain C functions called through ctypes (identifier/native.py); this stub only
// makes the shared library a regular extension module, so setuptools builds and installs it with
// the package (`pip install` / `make install`). sg_source_hash() returns the hash of the sources
// it was built from, so a stale build is detected and rebuilt.
#include <Python.h>

#include "common.h"

#ifndef SG_SOURCE_HASH
#define SG_SOURCE_HASH "unknown"
#endif

SG_EXPORT const char* sg_source_hash(void) { return SG_SOURCE_HASH; }

static struct PyModuleDef sg_module = {PyModuleDef_HEAD_INIT, "_native",
                                       "Native kernels of identifier (loaded with ctypes).", -1,
                                       nullptr};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&sg_module); }
