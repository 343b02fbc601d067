#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/render/block_pool.h>

#include <atomic>
#include <chrono>
#include <cstring>

namespace fathom {

BlockPool::BlockPool(const FvbReader& fvb)
    : m_fvb(fvb), m_grid(fvb.grid()), m_bpv(voxel_bytes(fvb.stored_type())), m_rescale(fvb.rescale()),
      m_level(fvb.block_count(), 0), m_slot(fvb.block_count(), 0), m_mean(fvb.block_count()) {
    for (size_t b = 0; b < fvb.block_count(); ++b) m_mean[b] = fvb.meta(b).mean;
}

size_t BlockPool::resident_bytes() const {
    size_t s = 0;
    for (const auto& slab : m_slab) s += slab.size();
    return s;
}

namespace {
template <class T> void store(const int32_t* c, int n, uint8_t* dst) {
    T* out = reinterpret_cast<T*>(dst);
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x)
                out[(z * n + y) * n + x] = T(std::clamp<int32_t>(c[(z * 16 + y) * 16 + x],
                                                                 std::numeric_limits<T>::min(),
                                                                 std::numeric_limits<T>::max()));
}
}  // namespace

BlockPool::Update BlockPool::apply(const LodSelection& sel) {
    FATHOM_THROW_IF(sel.level.size() != m_level.size(), InvalidArgument,
                    "a LOD selection for %zu blocks does not fit a pool of %zu", sel.level.size(),
                    m_level.size());
    FATHOM_THROW_IF(sel.resident_bytes > sel.budget_bytes, OutOfBudget,
                    "the LOD selection holds %zu bytes, above its budget of %zu", sel.resident_bytes,
                    sel.budget_bytes);
    const auto t0 = std::chrono::steady_clock::now();
    const size_t nb = m_level.size();
    // New slots: blocks of each level in block order.
    std::array<size_t, 5> count{};
    std::vector<uint32_t> slot(nb, 0);
    std::vector<uint32_t> changed;
    Update up;
    for (size_t b = 0; b < nb; ++b) {
        if (!sel.level[b]) continue;
        const int li = level_index(sel.level[b]);
        FATHOM_THROW_IF(li < 0, InvalidArgument, "block %zu: level %d is not 1, 2, 4, 8 or 16", b,
                        int(sel.level[b]));
        slot[b] = uint32_t(count[size_t(li)]++);
        if (sel.level[b] != m_level[b]) changed.push_back(uint32_t(b));
        else ++up.kept_blocks;
    }
    std::array<std::vector<uint8_t>, 5> slab;
    for (int li = 0; li < 5; ++li) {
        const size_t n = size_t(kBlockLevels[li]);
        slab[size_t(li)].resize(count[size_t(li)] * n * n * n * m_bpv);
    }
    // Keep what stays, then decode what changed.
    parallel_for(0, nb, 4096, [&](size_t b0, size_t b1) {
        for (size_t b = b0; b < b1; ++b) {
            if (!sel.level[b] || sel.level[b] != m_level[b]) continue;
            const int li = level_index(sel.level[b]);
            const size_t bytes = size_t(sel.level[b]) * sel.level[b] * sel.level[b] * m_bpv;
            std::memcpy(slab[size_t(li)].data() + slot[b] * bytes,
                        m_slab[size_t(li)].data() + m_slot[b] * bytes, bytes);
        }
    });
    const VoxelType type = m_fvb.stored_type();
    std::atomic<size_t> voxels{0};
    parallel_for(0, changed.size(), 8, [&](size_t i0, size_t i1) {
        alignas(64) int32_t c[kBlockVoxels];
        size_t local = 0;
        for (size_t i = i0; i < i1; ++i) {
            const size_t b = changed[i];
            const int n = sel.level[b], li = level_index(n);
            const size_t bytes = size_t(n) * n * n * m_bpv;
            if (sel.klass[b] == BlockClass::Flat && n == 1) {
                // One voxel holding the mean, which lies in [min, max] where the TF is constant
                // (the 5/3 DC coefficient need not).
                c[0] = int32_t(std::lround(m_rescale.to_stored(m_mean[b])));
            } else {
                m_fvb.decode(b, n, c);
            }
            uint8_t* dst = slab[size_t(li)].data() + slot[b] * bytes;
            switch (type) {
            case VoxelType::UInt8: store<uint8_t>(c, n, dst); break;
            case VoxelType::Int16: store<int16_t>(c, n, dst); break;
            default: store<uint16_t>(c, n, dst); break;
            }
            local += size_t(n) * n * n;
        }
        voxels += local;
    });
    m_decode_calls += changed.size();
    if (!changed.empty()) m_fvb.release_stream_pages();
    m_slab = std::move(slab);
    m_slot = std::move(slot);
    m_level = sel.level;
    up.decoded_blocks = changed.size();
    up.voxels_decoded = voxels;
    up.decode_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return up;
}

double BlockPool::voxel(int i, int j, int k) const {
    const size_t b = m_grid.index(i >> 4, j >> 4, k >> 4);
    const int n = m_level[b];
    if (n == 0) return m_mean[b];
    const int f = 16 / n;
    // Coarse sample s sits on voxel s·f (the 5/3 low-pass is centred on even samples): take
    // the nearest one.
    const int x = std::min(n - 1, ((i & 15) + f / 2) / f), y = std::min(n - 1, ((j & 15) + f / 2) / f),
              z = std::min(n - 1, ((k & 15) + f / 2) / f);
    return sample(b, x, y, z);
}

double BlockPool::sample(size_t b, int x, int y, int z) const {
    const int n = m_level[b];
    const size_t idx = size_t(m_slot[b]) * size_t(n) * n * n + size_t((z * n + y) * n + x);
    const uint8_t* slab = m_slab[size_t(level_index(n))].data();
    double s;
    switch (m_bpv) {
    case 1: s = slab[idx]; break;
    default:
        s = m_fvb.stored_type() == VoxelType::Int16 ? double(reinterpret_cast<const int16_t*>(slab)[idx])
                                                     : double(reinterpret_cast<const uint16_t*>(slab)[idx]);
    }
    return m_rescale.to_physical(s);
}

}  // namespace fathom
