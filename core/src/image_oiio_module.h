#pragma once
// The C interface of the OpenImageIO module (image_oiio_module.cpp), which image.cpp loads
// with dlopen: the functions' names, what they take and what they return.
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/// File name of the module, looked for beside the executable, in $FATHOM_MODULE_DIR or in
/// the build folder.
#define FATHOM_OIIO_MODULE "libfathom_image_oiio.so"

/// Returns of fathom_oiio_read besides 0 (success).
#define FATHOM_OIIO_CORRUPT 1   /* not an image, damaged, or a nonsense size */
#define FATHOM_OIIO_TOO_LARGE 2 /* more pixels than allowed, or no memory for them */

/// Pixels read as float, `channels` per pixel, row 0 at the top; free with fathom_oiio_free.
typedef struct {
    float* pixels;
    int width, height, channels;
    int is_float; /* 1 when the file holds floating-point samples */
} FathomOiioPixels;

/// Writes width × height pixels of `channels` samples of `bits` (8, 16 or 32 = float) bits,
/// tagged linear or sRGB, to `path` in the format its extension names. 0 on success; else
/// non-zero with a message in err.
typedef int (*FathomOiioWrite)(const char* path, int width, int height, int channels, int bits,
                               const void* data, int linear, char* err, size_t err_size);
/// Reads `path` (any format OpenImageIO knows) into *result. 0 on success.
typedef int (*FathomOiioRead)(const char* path, size_t max_pixels, FathomOiioPixels* result,
                              char* err, size_t err_size);
typedef void (*FathomOiioFree)(float* pixels);

int fathom_oiio_write(const char* path, int width, int height, int channels, int bits,
                      const void* data, int linear, char* err, size_t err_size);
int fathom_oiio_read(const char* path, size_t max_pixels, FathomOiioPixels* result, char* err,
                     size_t err_size);
void fathom_oiio_free(float* pixels);

#ifdef __cplusplus
}
#endif
