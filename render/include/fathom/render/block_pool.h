#pragma once
/// The budget-bounded pool of decoded blocks, each at the level the LOD selection chose.
#include <fathom/codec/fvb.h>
#include <fathom/render/lod.h>

#include <array>
#include <cstdint>
#include <vector>

namespace fathom {

/// Decoded blocks in size-class slabs (one per level), plus the block index table the
/// renderer reads: level and slot per block.
class BlockPool {
  public:
    explicit BlockPool(const FvbReader& fvb);

    /// What applying a selection cost.
    struct Update {
        size_t decoded_blocks = 0;  ///< blocks whose level changed and were decoded
        size_t kept_blocks = 0;     ///< resident blocks whose level stayed
        size_t voxels_decoded = 0;
        double decode_ms = 0;
    };
    /// Makes the pool hold `selection`: decodes only the blocks whose level changed, in
    /// parallel; unchanged blocks keep their samples and, mostly, their slots. Blocks entering
    /// a size class reuse the slots others left; a class that shrinks is compacted and cut
    /// before any class grows, so resident bytes end at selection.resident_bytes ≤ its budget.
    /// Classes grow and shrink by chunks, so no resident slot is copied to make room (at most
    /// one class's last chunk, ≤ 2 MiB, is briefly held twice).
    Update apply(const LodSelection& selection);

    const FvbReader& fvb() const { return m_fvb; }
    /// 0 (not resident), 1, 2, 4, 8 or 16.
    int level(size_t b) const { return m_level[b]; }
    /// Voxel bytes allocated for the slabs.
    size_t resident_bytes() const;
    /// Blocks decoded since construction (for tests: empty blocks are never decoded).
    size_t decode_calls() const { return m_decode_calls; }

    /// The physical value the pool stands for at voxel (i, j, k), nearest-block: the coarse
    /// sample covering that voxel in its block, or the block mean when it is not resident.
    double voxel(int i, int j, int k) const;
    /// Physical value of coarse sample (x, y, z) of resident block b (each < its level).
    double sample(size_t b, int x, int y, int z) const;
    /// Physical mean of block b rounded to the nearest stored value (what a non-resident block
    /// stands for: a value its voxels could hold, so that a brick's apron carries it exactly).
    double mean(size_t b) const { return m_mean[b]; }
    /// Per block, the physical {min, max} of its resident samples as decoded (a coarse level's
    /// approximation may leave the block's metadata range), kept by apply() as it decodes;
    /// {+inf, −inf} when the block is not resident.
    const std::vector<std::array<float, 2>>& sample_ranges() const { return m_range; }
    const BlockGrid& grid() const { return m_grid; }
    /// Stored samples of resident block b (level³ values of the .fvb's stored type, x fastest);
    /// null when b is not resident. Valid until the next apply().
    const void* block_samples(size_t b) const;
    /// Physical = slope · stored + intercept.
    const Rescale& rescale() const { return m_rescale; }
    /// Changes whenever apply() changes a level or moves a slot, so renderers know when to
    /// rebuild what they derive from the pool.
    uint64_t generation() const { return m_generation; }

  private:
    /// One size class's slots, in chunks of 2 MiB (huge pages where the kernel offers them).
    /// Every chunk is full but the last, which holds exactly the slots in use, so allocated
    /// bytes are the slots' bytes; resizing moves at most the last chunk, never the others.
    class Slab {
      public:
        explicit Slab(size_t slot_bytes);
        uint8_t* slot(size_t s) {
            return m_chunks[s / m_chunk_slots].data + (s % m_chunk_slots) * m_slot_bytes;
        }
        const uint8_t* slot(size_t s) const {
            return m_chunks[s / m_chunk_slots].data + (s % m_chunk_slots) * m_slot_bytes;
        }
        size_t slots() const { return m_slots; }
        size_t bytes() const { return m_slots * m_slot_bytes; }
        /// Keeps the first min(slots(), n) slots' contents; new slots are zero.
        void resize(size_t n);

      private:
        struct Chunk {
            uint8_t* data = nullptr;
            size_t bytes = 0;
            Chunk() = default;
            explicit Chunk(size_t n);
            Chunk(Chunk&& o) noexcept : data(o.data), bytes(o.bytes) {
                o.data = nullptr, o.bytes = 0;
            }
            Chunk& operator=(Chunk&& o) noexcept;
            ~Chunk();
        };
        size_t m_slot_bytes, m_chunk_slots, m_slots = 0;
        std::vector<Chunk> m_chunks;
    };

    const FvbReader& m_fvb;
    BlockGrid m_grid;
    size_t m_bpv;
    Rescale m_rescale;
    std::vector<uint8_t> m_level;
    std::vector<uint32_t> m_slot;
    std::vector<float> m_mean;  ///< physical block means, for non-resident blocks
    std::vector<std::array<float, 2>> m_range;  ///< see sample_ranges()
    std::vector<Slab> m_slab;   ///< per level (1, 2, 4, 8, 16): slots of n³ stored values
    size_t m_decode_calls = 0;
    uint64_t m_generation = 0;
};

}  // namespace fathom
