#include <fathom/core/error.h>
#include <fathom/core/huge_pages.h>
#include <fathom/core/parallel.h>
#include <fathom/render/block_pool.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>

namespace fathom {

BlockPool::BlockPool(const FvbReader& fvb)
    : m_fvb(fvb),
      m_grid(fvb.grid()),
      m_bpv(voxel_bytes(fvb.stored_type())),
      m_rescale(fvb.rescale()),
      m_level(fvb.block_count(), 0),
      m_slot(fvb.block_count(), 0),
      m_mean(fvb.block_count()),
      m_range(fvb.block_count(), {INFINITY, -INFINITY}) {
    // A block left out stands for its mean rounded to a stored value, so that every path
    // (the face path, the interblock blend, a brick's apron of 16-bit samples) reads one value.
    const auto [lo, hi] = voxel_limits(fvb.stored_type());
    for (size_t b = 0; b < fvb.block_count(); ++b) {
        const double stored = std::nearbyint(m_rescale.to_stored(fvb.meta(b).mean));
        m_mean[b] = float(m_rescale.to_physical(std::clamp(stored, lo, hi)));
    }
    for (int n : kBlockLevels) m_slab.emplace_back(size_t(n) * n * n * m_bpv);
}

size_t BlockPool::resident_bytes() const {
    size_t s = 0;
    for (const auto& slab : m_slab) s += slab.bytes();
    return s;
}

BlockPool::Slab::Chunk::Chunk(size_t n) : data(static_cast<uint8_t*>(huge_alloc(n))), bytes(n) {}

BlockPool::Slab::Chunk& BlockPool::Slab::Chunk::operator=(Chunk&& o) noexcept {
    std::swap(data, o.data);
    std::swap(bytes, o.bytes);
    return *this;
}

BlockPool::Slab::Chunk::~Chunk() {
    huge_free(data, bytes);
}

BlockPool::Slab::Slab(size_t slot_bytes)
    : m_slot_bytes(slot_bytes), m_chunk_slots(std::max<size_t>(1, kHugePageBytes / slot_bytes)) {}

void BlockPool::Slab::resize(size_t n) {
    const size_t chunks = (n + m_chunk_slots - 1) / m_chunk_slots;
    m_chunks.resize(chunks);
    for (size_t c = 0; c < chunks; ++c) {
        // Only the old and the new last chunk can be partly filled: reallocate those whose
        // size differs, keeping their first bytes.
        const size_t want = std::min(m_chunk_slots, n - c * m_chunk_slots) * m_slot_bytes;
        if (m_chunks[c].bytes == want) continue;
        Chunk exact(want);
        if (m_chunks[c].data)
            std::memcpy(exact.data, m_chunks[c].data, std::min(want, m_chunks[c].bytes));
        m_chunks[c] = std::move(exact);
    }
    m_chunks.shrink_to_fit();
    m_slots = n;
}

namespace {
/// Stores the n³ decoded values as T (clamped to its range); returns their stored {min, max}.
template <class T>
std::array<int32_t, 2> store(const int32_t* c, int n, uint8_t* dst) {
    T* out = reinterpret_cast<T*>(dst);
    int32_t lo = INT32_MAX, hi = INT32_MIN;
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) {
                const int32_t v =
                    std::clamp<int32_t>(c[(z * 16 + y) * 16 + x], std::numeric_limits<T>::min(),
                                        std::numeric_limits<T>::max());
                out[(z * n + y) * n + x] = T(v);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
            }
    return {lo, hi};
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
    Update up;
    // Per size class: the slots blocks leave and the blocks that enter.
    std::array<std::vector<uint32_t>, 5> freed, entering;
    for (size_t b = 0; b < nb; ++b) {
        const int to = sel.level[b];
        FATHOM_THROW_IF(to != 0 && level_index(to) < 0, InvalidArgument,
                        "block %zu: level %d is not 1, 2, 4, 8 or 16", b, to);
        if (to == m_level[b]) {
            up.kept_blocks += to != 0;
            continue;
        }
        if (m_level[b]) freed[size_t(level_index(m_level[b]))].push_back(m_slot[b]);
        if (to) entering[size_t(level_index(to))].push_back(uint32_t(b));
    }
    // Owner of every slot, so a slot can be moved when its class shrinks.
    std::array<std::vector<uint32_t>, 5> owner;
    for (int li = 0; li < 5; ++li) {
        owner[size_t(li)].assign(m_slab[size_t(li)].slots(), UINT32_MAX);
    }
    for (size_t b = 0; b < nb; ++b)
        if (m_level[b] && m_level[b] == sel.level[b]) owner[size_t(level_index(m_level[b]))][m_slot[b]] = uint32_t(b);

    // Shrink the classes that lose slots first, so the pool never holds more than the budget.
    std::vector<uint32_t> to_decode;
    for (int pass = 0; pass < 2; ++pass) {
        for (int li = 0; li < 5; ++li) {
            auto& fr = freed[size_t(li)];
            auto& en = entering[size_t(li)];
            const bool shrinking = fr.size() > en.size();
            if ((pass == 0) != shrinking) continue;
            const size_t slot_bytes = size_t(kBlockLevels[li]) * kBlockLevels[li] * kBlockLevels[li] * m_bpv;
            auto& slab = m_slab[size_t(li)];
            auto& own = owner[size_t(li)];
            // Entering blocks reuse freed slots.
            std::sort(fr.begin(), fr.end());
            const size_t reuse = std::min(fr.size(), en.size());
            for (size_t i = 0; i < reuse; ++i) {
                m_slot[en[i]] = fr[i];
                own[fr[i]] = en[i];
                to_decode.push_back(en[i]);
            }
            if (shrinking) {
                // Fill the remaining holes with the blocks in the last slots, then cut the tail.
                std::vector<uint32_t> holes(fr.begin() + long(reuse), fr.end());
                size_t used = own.size();
                size_t h = 0;
                while (h < holes.size()) {
                    while (used > 0 && own[used - 1] == UINT32_MAX) --used;
                    if (holes[h] >= used) break;
                    const uint32_t moved = own[used - 1];
                    std::memcpy(slab.slot(holes[h]), slab.slot(used - 1), slot_bytes);
                    own[holes[h]] = moved;
                    m_slot[moved] = holes[h];
                    own[used - 1] = UINT32_MAX;
                    ++h;
                }
                while (used > 0 && own[used - 1] == UINT32_MAX) --used;
                own.resize(used);
                slab.resize(used);
            } else if (en.size() > reuse) {
                const size_t first = own.size();
                const size_t grow = en.size() - reuse;
                slab.resize(first + grow);
                own.resize(first + grow, UINT32_MAX);
                for (size_t i = 0; i < grow; ++i) {
                    const uint32_t b = en[reuse + i];
                    m_slot[b] = uint32_t(first + i);
                    own[first + i] = b;
                    to_decode.push_back(b);
                }
            }
        }
    }
    for (size_t b = 0; b < nb; ++b) {
        if (sel.level[b] == 0) m_range[b] = {INFINITY, -INFINITY};
        m_level[b] = sel.level[b];
    }

    const VoxelType type = m_fvb.stored_type();
    std::atomic<size_t> voxels{0};
    // In file order and in batches, each batch's stream pages handed back before the next: the
    // mapped pages a decode touches count as resident memory, and a full-body skin frame once
    // held 145 MB of them at its peak.
    std::sort(to_decode.begin(), to_decode.end());
    constexpr size_t kBatch = 2048;
    for (size_t batch = 0; batch < to_decode.size(); batch += kBatch) {
        const size_t batch_end = std::min(to_decode.size(), batch + kBatch);
        parallel_for(batch, batch_end, 8, [&](size_t i0, size_t i1) {
            alignas(64) int32_t c[kBlockVoxels];
            size_t local = 0;
            m_fvb.map_stream_pages({to_decode.data() + i0, i1 - i0}, m_level);
            for (size_t i = i0; i < i1; ++i) {
                const size_t b = to_decode[i];
                const int n = m_level[b], li = level_index(n);
                if (sel.klass[b] == BlockClass::Flat && n == 1) {
                    // One voxel holding the mean, which lies in [min, max] where the TF is constant
                    // (the 5/3 DC coefficient need not).
                    c[0] = int32_t(std::lround(m_rescale.to_stored(m_mean[b])));
                } else {
                    m_fvb.decode(b, n, c);
                }
                uint8_t* dst = m_slab[size_t(li)].slot(m_slot[b]);
                std::array<int32_t, 2> r;
                switch (type) {
                    case VoxelType::UInt8:
                        r = store<uint8_t>(c, n, dst);
                        break;
                    case VoxelType::Int16:
                        r = store<int16_t>(c, n, dst);
                        break;
                    default:
                        r = store<uint16_t>(c, n, dst);
                        break;
                }
                const double lo = m_rescale.to_physical(double(r[0])),
                             hi = m_rescale.to_physical(double(r[1]));
                m_range[b] = {float(std::min(lo, hi)), float(std::max(lo, hi))};
                local += size_t(n) * n * n;
            }
            voxels += local;
        });
        m_fvb.release_stream_pages(to_decode[batch], to_decode[batch_end - 1]);
    }
    m_decode_calls += to_decode.size();
    // Slots and slabs move only when some block changes level; otherwise renderers may keep what
    // they derived from the pool.
    bool changed = false;
    for (int li = 0; li < 5; ++li) changed = changed || !freed[size_t(li)].empty() || !entering[size_t(li)].empty();
    if (changed) ++m_generation;
    up.decoded_blocks = to_decode.size();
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

const void* BlockPool::block_samples(size_t b) const {
    const int n = m_level[b];
    if (n == 0) return nullptr;
    return m_slab[size_t(level_index(n))].slot(m_slot[b]);
}

double BlockPool::sample(size_t b, int x, int y, int z) const {
    const int n = m_level[b];
    const size_t idx = size_t((z * n + y) * n + x);
    const uint8_t* slab = m_slab[size_t(level_index(n))].slot(m_slot[b]);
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
