#pragma once
/// Coding of one 16³ block: 5/3 wavelet, optional dead-zone quantization, and adaptive
/// Golomb–Rice coding, coarse to fine, so that a level-n decode reads only a prefix.
#include <fathom/codec/wavelet.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace fathom {

/// Byte lengths of a block stream up to and including each level (1, 2, 4, 8, 16).
using LevelEnds = std::array<uint32_t, 5>;

/// Index of a resolution n ∈ {1, 2, 4, 8, 16} in kBlockLevels; −1 for anything else.
int level_index(int n);

/// Encodes a 16³ block of stored integers (x fastest). `qstep` 1 is lossless; larger steps
/// quantize the detail coefficients with a dead zone. Appends to `out`; returns level ends
/// relative to the block's first byte.
LevelEnds encode_block(const int32_t* voxels, int qstep, std::vector<uint8_t>& out);

/// The same from forward-transformed coefficients (wavelet_forward_53 of the voxels).
LevelEnds encode_coefficients(const int32_t* coeffs, int qstep, std::vector<uint8_t>& out);

/// Turns forward coefficients into those a decoder reconstructs at quantizer step `qstep`:
/// every detail quantized and dequantized, in place (nothing changes for qstep 1).
/// wavelet_inverse_53(coeffs, n) then gives exactly what decode_block(…, n, …) returns.
void quantize_details(int32_t* coeffs, int qstep);

/// Decodes the first `n`³ approximation (n ∈ {1,2,4,8,16}) of a block stream of `size` bytes
/// into `out` (stride 16 in Mallat layout: sample (x,y,z) at out[(z·16 + y)·16 + x]).
/// `out` must hold 16³ values. Returns false when the stream is inconsistent (corrupt).
bool decode_block(const uint8_t* data, const LevelEnds& ends, int qstep, int n, int32_t* out);

}  // namespace fathom
