// fathom's lossless codec beside the peers it must beat (ANCHORS.md, "Lossless codecs"), on the
// same voxels in one run: compression ratio (raw 16-bit bytes / coded bytes), encode and
// decode speed (SetBytesProcessed: raw 16-bit bytes per second; SetItemsProcessed: voxels/s).
//
// Datasets: the LIDC chest CT and the TotalSegmentator CT from ../shared/data (or $FATHOM_DATA,
// relative to the working directory: run from the repository root), and a body phantom.
//
// fathom:  whole-volume pack_volume and FvbReader::decode_volume(16) at 1 and 2 threads; bare
//          encode_block over all blocks (1 thread, no metadata pass); and FvbReader::decode of
//          every block at each level n (1 thread), in full-resolution bytes per second.
// Peers (each compiled in only when found; all single-threaded):
//          zstd −3 and −19 on the whole volume's bytes; CharLS JPEG-LS, OpenJPH HTJ2K and
//          OpenJPEG JPEG 2000 5/3, lossless, one 2-D codestream per z-slice. The 2-D codecs get
//          the values shifted to start at 0 (value − volume minimum) with the fewest bits that
//          hold them, as a DICOM encoder given BitsStored would.
// Every round trip is checked exact; a mismatch aborts that benchmark with an error.
#include <fathom/codec/block_codec.h>
#include <fathom/codec/fvb.h>
#include <fathom/core/error.h>
#include <fathom/core/parallel.h>
#include <fathom/core/phantom.h>
#include <fathom/core/volume_io.h>

#include <benchmark/benchmark.h>

#include "cached_phantom.h"

#if FATHOM_HAVE_ZSTD
#include <zstd.h>
#endif
#if FATHOM_HAVE_CHARLS
#include <charls/charls.h>
#endif
#if FATHOM_HAVE_OPENJPH
// ojph_arch.h defines OJPH_EXPORT, which ojph_codestream.h uses without including it.
#include <openjph/ojph_arch.h>
#include <openjph/ojph_codestream.h>
#include <openjph/ojph_file.h>
#include <openjph/ojph_mem.h>
#include <openjph/ojph_params.h>
#endif
#if FATHOM_HAVE_OPENJPEG
#include <openjpeg.h>
#endif

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <unistd.h>
#include <vector>

namespace {

namespace fs = std::filesystem;

// ---- datasets ----

/// One test volume, loaded once, with the views every codec needs.
struct Dataset {
    std::string name;
    std::string error;             ///< why it could not be loaded; empty when it was
    fathom::Volume volume;         ///< the stored integers as read (int16 or uint16)
    std::vector<uint16_t> shifted;  ///< value − lowest, for the 2-D codecs
    int32_t lowest = 0;
    int bits = 16;                 ///< bits `shifted` needs (at least 9: 16-bit containers)
    int width = 0, height = 0, slices = 0;
    size_t raw_bytes = 0;  ///< voxels × 2
    size_t voxels = 0;
    std::string fvb_path;  ///< the lossless .fvb, packed on first use
};

fs::path scratch_dir() {
    static const fs::path dir = [] {
        fs::path d = fs::temp_directory_path() /
                     ("fathom_codec_bench_" + std::to_string(static_cast<long>(::getpid())));
        fs::create_directories(d);
        return d;
    }();
    return dir;
}

Dataset load(const std::string& name) {
    Dataset d;
    d.name = name;
    try {
        if (name == "phantom") {
            fathom::PhantomSpec spec;
            spec.dims = {256, 256, 256};
            spec.spacing = {1.8, 1.8, 7.0};
            d.volume = fathom::make_body_phantom(spec);
        } else {
            const std::string rel = name == "lidc" ? "lidc_chest_ct_dicom"
                                                   : "totalseg_ct_torso_nifti/example_ct.nii.gz";
            const std::string path = fathom::bench::data_root() + "/" + rel;
            if (!fs::exists(path)) {
                d.error = path + " not found: run from the repository root, or set FATHOM_DATA "
                                 "to the folder that holds the test volumes";
                return d;
            }
            d.volume = fathom::read_volume(path);
        }
    } catch (const std::exception& e) {
        d.error = e.what();
        return d;
    }
    const fathom::VoxelType t = d.volume.type();
    if (t != fathom::VoxelType::Int16 && t != fathom::VoxelType::UInt16) {
        d.error = std::string("stored type is ") + fathom::voxel_type_name(t) +
                  "; this benchmark compares 16-bit integer volumes";
        return d;
    }
    const fathom::Vec3i dims = d.volume.dims();
    d.width = dims.x;
    d.height = dims.y;
    d.slices = dims.z;
    d.voxels = d.volume.voxel_count();
    d.raw_bytes = d.voxels * 2;
    d.lowest = int32_t(d.volume.stored_range().first);
    d.shifted.resize(d.voxels);
    uint32_t top = 0;
    fathom::visit_voxels(d.volume, [&](const auto* p) {
        if constexpr (std::is_integral_v<std::remove_cv_t<std::remove_pointer_t<decltype(p)>>>) {
            for (size_t i = 0; i < d.voxels; ++i) {
                const uint32_t v = uint32_t(int32_t(p[i]) - d.lowest);
                d.shifted[i] = uint16_t(v);
                top = std::max(top, v);
            }
        }
    });
    d.bits = std::max(9, int(std::bit_width(top)));
    std::fprintf(stderr, "codec_bench: %s: %d x %d x %d %s, stored %d..%d, %d bits after the shift\n",
                 name.c_str(), d.width, d.height, d.slices, fathom::voxel_type_name(t), d.lowest,
                 int(d.lowest + int32_t(top)), d.bits);
    return d;
}

Dataset& dataset(const std::string& name) {
    static std::map<std::string, std::unique_ptr<Dataset>> cache;
    auto& slot = cache[name];
    if (!slot) slot = std::make_unique<Dataset>(load(name));
    return *slot;
}

/// The dataset, or nullptr after reporting why it is missing.
Dataset* require(benchmark::State& state, const std::string& name) {
    Dataset& d = dataset(name);
    if (!d.error.empty()) {
        state.SkipWithError((name + ": " + d.error).c_str());
        return nullptr;
    }
    return &d;
}

void set_throughput(benchmark::State& state, const Dataset& d) {
    state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(d.raw_bytes));
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(d.voxels));
}

// ---- fathom ----

/// Packs the dataset losslessly once and returns the file.
const std::string& packed(Dataset& d) {
    if (d.fvb_path.empty()) {
        const std::string path = (scratch_dir() / (d.name + ".fvb")).string();
        fathom::pack_volume(d.volume, path);
        d.fvb_path = path;
    }
    return d.fvb_path;
}

void fathom_encode(benchmark::State& state, const std::string& name, int threads) {
    Dataset* d = require(state, name);
    if (!d) return;
    const fathom::ThreadLimit limit(threads);
    const std::string path = (scratch_dir() / (name + "_encode.fvb")).string();
    fathom::PackStats stats;
    try {
        for (auto _ : state) stats = fathom::pack_volume(d->volume, path);
    } catch (const std::exception& e) {
        state.SkipWithError(e.what());
        return;
    }
    fs::remove(path);
    set_throughput(state, *d);
    state.counters["ratio"] = double(d->raw_bytes) / double(stats.packed_bytes);
}

void fathom_decode(benchmark::State& state, const std::string& name, int threads) {
    Dataset* d = require(state, name);
    if (!d) return;
    try {
        const std::string& path = packed(*d);
        const fathom::ThreadLimit limit(threads);
        fathom::Volume out;
        size_t file_bytes = 0;
        for (auto _ : state) {
            const fathom::FvbReader reader(path);
            out = reader.decode_volume(16);
            file_bytes = reader.file_bytes();
            benchmark::DoNotOptimize(out.bytes());
        }
        if (out.type() != d->volume.type() || out.byte_count() != d->volume.byte_count() ||
            std::memcmp(out.bytes(), d->volume.bytes(), out.byte_count()) != 0) {
            state.SkipWithError("fathom: the lossless round trip is not exact");
            return;
        }
        set_throughput(state, *d);
        state.counters["ratio"] = double(d->raw_bytes) / double(file_bytes);
    } catch (const std::exception& e) {
        state.SkipWithError(e.what());
    }
}

/// encode_block over every block, without the packer's metadata pass or file: the coder alone.
/// Ratio counts the streams plus the 136 B/block of table and metadata an .fvb adds.
void fathom_block_encode(benchmark::State& state, const std::string& name) {
    Dataset* d = require(state, name);
    if (!d) return;
    const fathom::BlockGrid grid(d->volume.dims());
    // Blocks gathered once, edges replicated as the packer does.
    std::vector<int32_t> blocks(grid.count() * fathom::kBlockVoxels);
    fathom::visit_voxels(d->volume, [&](const auto* p) {
        if constexpr (std::is_integral_v<std::remove_cv_t<std::remove_pointer_t<decltype(p)>>>) {
            for (size_t b = 0; b < grid.count(); ++b) {
                const fathom::Vec3i o = grid.origin(b);
                int32_t* blk = blocks.data() + b * fathom::kBlockVoxels;
                for (int z = 0; z < 16; ++z)
                    for (int y = 0; y < 16; ++y)
                        for (int x = 0; x < 16; ++x)
                            blk[(z * 16 + y) * 16 + x] = p[d->volume.index(
                                std::min(o.x + x, d->width - 1), std::min(o.y + y, d->height - 1),
                                std::min(o.z + z, d->slices - 1))];
            }
        }
    });
    std::vector<uint8_t> out;
    out.reserve(d->raw_bytes);
    for (auto _ : state) {
        out.clear();
        for (size_t b = 0; b < grid.count(); ++b)
            benchmark::DoNotOptimize(
                fathom::encode_block(blocks.data() + b * fathom::kBlockVoxels, 1, out));
    }
    set_throughput(state, *d);
    state.counters["ratio"] =
        double(d->raw_bytes) /
        double(out.size() + grid.count() * (sizeof(fathom::BlockEntry) + sizeof(fathom::BlockMeta)));
}

/// FvbReader::decode of every block at level n, one thread; bytes are the full-resolution
/// bytes the blocks stand for, so level-n MB/s compare directly with full decodes.
void fathom_level_decode(benchmark::State& state, const std::string& name, int n) {
    Dataset* d = require(state, name);
    if (!d) return;
    try {
        const fathom::FvbReader reader(packed(*d));
        const int li = fathom::level_index(n);
        size_t read = 0;
        for (size_t b = 0; b < reader.block_count(); ++b) read += reader.entry(b).ends[size_t(li)];
        alignas(64) int32_t out[fathom::kBlockVoxels];
        for (auto _ : state) {
            for (size_t b = 0; b < reader.block_count(); ++b) {
                reader.decode(b, n, out);
                benchmark::DoNotOptimize(out[0]);
            }
        }
        set_throughput(state, *d);
        state.counters["stream_fraction"] = double(read) / double(reader.stream_bytes());
    } catch (const std::exception& e) {
        state.SkipWithError(e.what());
    }
}

// ---- peers ----

/// A peer's coded form of one dataset: one stream (zstd) or one per slice.
using Streams = std::vector<std::vector<uint8_t>>;

size_t total_bytes(const Streams& s) {
    size_t n = 0;
    for (const auto& v : s) n += v.size();
    return n;
}

/// A lossless peer: encodes the dataset into streams, decodes them into 16-bit values that
/// must equal `reference(d)`.
struct Peer {
    std::string name;
    std::function<void(const Dataset&, Streams&)> encode;
    std::function<void(const Dataset&, const Streams&, uint16_t*)> decode;
    bool whole_volume = false;  ///< compares the stored bytes, not the shifted slices
};

const uint16_t* reference(const Dataset& d, const Peer& p) {
    return p.whole_volume ? reinterpret_cast<const uint16_t*>(d.volume.bytes()) : d.shifted.data();
}

/// Last encode of each (dataset, peer), so decode benchmarks need not re-encode (zstd −19).
std::map<std::string, Streams>& encoded_cache() {
    static std::map<std::string, Streams> cache;
    return cache;
}

bool exact(const Dataset& d, const Peer& p, const Streams& s, std::vector<uint16_t>& scratch) {
    scratch.assign(d.voxels, 0);
    p.decode(d, s, scratch.data());
    return std::memcmp(scratch.data(), reference(d, p), d.raw_bytes) == 0;
}

void peer_encode(benchmark::State& state, const std::string& name, const Peer& peer) {
    Dataset* d = require(state, name);
    if (!d) return;
    Streams s;
    try {
        for (auto _ : state) peer.encode(*d, s);
        std::vector<uint16_t> scratch;
        if (!exact(*d, peer, s, scratch)) {
            state.SkipWithError((peer.name + ": the lossless round trip is not exact").c_str());
            return;
        }
    } catch (const std::exception& e) {
        state.SkipWithError((peer.name + ": " + e.what()).c_str());
        return;
    }
    set_throughput(state, *d);
    state.counters["ratio"] = double(d->raw_bytes) / double(total_bytes(s));
    encoded_cache()[name + "/" + peer.name] = std::move(s);
}

void peer_decode(benchmark::State& state, const std::string& name, const Peer& peer) {
    Dataset* d = require(state, name);
    if (!d) return;
    try {
        Streams& s = encoded_cache()[name + "/" + peer.name];
        if (s.empty()) peer.encode(*d, s);
        std::vector<uint16_t> out(d->voxels);
        for (auto _ : state) {
            peer.decode(*d, s, out.data());
            benchmark::DoNotOptimize(out.data());
        }
        if (std::memcmp(out.data(), reference(*d, peer), d->raw_bytes) != 0) {
            state.SkipWithError((peer.name + ": the lossless round trip is not exact").c_str());
            return;
        }
        set_throughput(state, *d);
        state.counters["ratio"] = double(d->raw_bytes) / double(total_bytes(s));
    } catch (const std::exception& e) {
        state.SkipWithError((peer.name + ": " + e.what()).c_str());
    }
}

#if FATHOM_HAVE_ZSTD
Peer zstd_peer(int level) {
    Peer p;
    p.name = "zstd-" + std::to_string(level);
    p.whole_volume = true;
    p.encode = [level](const Dataset& d, Streams& s) {
        static ZSTD_CCtx* const cctx = ZSTD_createCCtx();
        s.resize(1);
        s[0].resize(ZSTD_compressBound(d.raw_bytes));
        const size_t n = ZSTD_compressCCtx(cctx, s[0].data(), s[0].size(), d.volume.bytes(),
                                           d.raw_bytes, level);
        if (ZSTD_isError(n)) throw std::runtime_error(ZSTD_getErrorName(n));
        s[0].resize(n);
    };
    p.decode = [](const Dataset& d, const Streams& s, uint16_t* out) {
        static ZSTD_DCtx* const dctx = ZSTD_createDCtx();
        const size_t n = ZSTD_decompressDCtx(dctx, out, d.raw_bytes, s[0].data(), s[0].size());
        if (ZSTD_isError(n) || n != d.raw_bytes) throw std::runtime_error("zstd: bad stream");
    };
    return p;
}
#endif

#if FATHOM_HAVE_CHARLS
Peer charls_peer() {
    Peer p;
    p.name = "charls";
    p.encode = [](const Dataset& d, Streams& s) {
        const size_t slice = size_t(d.width) * size_t(d.height);
        s.resize(size_t(d.slices));
        for (int k = 0; k < d.slices; ++k) {
            charls::jpegls_encoder enc;
            enc.frame_info({uint32_t(d.width), uint32_t(d.height), d.bits, 1});
            std::vector<uint8_t>& out = s[size_t(k)];
            out.resize(enc.estimated_destination_size());
            enc.destination(out.data(), out.size());
            out.resize(enc.encode(d.shifted.data() + size_t(k) * slice, slice * 2));
        }
    };
    p.decode = [](const Dataset& d, const Streams& s, uint16_t* out) {
        const size_t slice = size_t(d.width) * size_t(d.height);
        for (int k = 0; k < d.slices; ++k) {
            const charls::jpegls_decoder dec(s[size_t(k)].data(), s[size_t(k)].size(), true);
            dec.decode(out + size_t(k) * slice, slice * 2);
        }
    };
    return p;
}
#endif

#if FATHOM_HAVE_OPENJPH
Peer openjph_peer() {
    Peer p;
    p.name = "openjph";
    p.encode = [](const Dataset& d, Streams& s) {
        const size_t slice = size_t(d.width) * size_t(d.height);
        s.resize(size_t(d.slices));
        for (int k = 0; k < d.slices; ++k) {
            ojph::mem_outfile file;
            file.open(slice);
            ojph::codestream cs;
            ojph::param_siz siz = cs.access_siz();
            siz.set_image_extent(ojph::point(ojph::ui32(d.width), ojph::ui32(d.height)));
            siz.set_num_components(1);
            siz.set_component(0, ojph::point(1, 1), ojph::ui32(d.bits), false);
            siz.set_image_offset(ojph::point(0, 0));
            siz.set_tile_size(ojph::size(ojph::ui32(d.width), ojph::ui32(d.height)));
            siz.set_tile_offset(ojph::point(0, 0));
            ojph::param_cod cod = cs.access_cod();
            cod.set_num_decomposition(5);
            cod.set_block_dims(64, 64);
            cod.set_progression_order("RPCL");
            cod.set_color_transform(false);
            cod.set_reversible(true);
            cs.set_planar(false);
            cs.write_headers(&file);
            ojph::ui32 comp = 0;
            ojph::line_buf* line = cs.exchange(nullptr, comp);
            const uint16_t* src = d.shifted.data() + size_t(k) * slice;
            for (int y = 0; y < d.height; ++y) {
                const uint16_t* row = src + size_t(y) * size_t(d.width);
                for (int x = 0; x < d.width; ++x) line->i32[x] = row[x];
                line = cs.exchange(line, comp);
            }
            cs.flush();
            s[size_t(k)].assign(file.get_data(), file.get_data() + file.tell());
            cs.close();
        }
    };
    p.decode = [](const Dataset& d, const Streams& s, uint16_t* out) {
        const size_t slice = size_t(d.width) * size_t(d.height);
        for (int k = 0; k < d.slices; ++k) {
            ojph::mem_infile file;
            file.open(s[size_t(k)].data(), s[size_t(k)].size());
            ojph::codestream cs;
            cs.read_headers(&file);
            cs.set_planar(false);
            cs.create();
            uint16_t* dst = out + size_t(k) * slice;
            for (int y = 0; y < d.height; ++y) {
                ojph::ui32 comp = 0;
                const ojph::line_buf* line = cs.pull(comp);
                uint16_t* row = dst + size_t(y) * size_t(d.width);
                for (int x = 0; x < d.width; ++x) row[x] = uint16_t(line->i32[x]);
            }
            cs.close();
        }
    };
    return p;
}
#endif

#if FATHOM_HAVE_OPENJPEG
/// An OpenJPEG stream over memory: writes grow `out`; reads come from [in, in + size).
struct OpjMemory {
    std::vector<uint8_t>* out = nullptr;
    const uint8_t* in = nullptr;
    size_t size = 0, pos = 0;
};

OPJ_SIZE_T opj_mem_read(void* buf, OPJ_SIZE_T n, void* user) {
    auto* m = static_cast<OpjMemory*>(user);
    if (m->pos >= m->size) return OPJ_SIZE_T(-1);
    const size_t k = std::min(size_t(n), m->size - m->pos);
    std::memcpy(buf, m->in + m->pos, k);
    m->pos += k;
    return k;
}

OPJ_SIZE_T opj_mem_write(void* buf, OPJ_SIZE_T n, void* user) {
    auto* m = static_cast<OpjMemory*>(user);
    if (m->out->size() < m->pos + n) m->out->resize(m->pos + n);
    std::memcpy(m->out->data() + m->pos, buf, n);
    m->pos += n;
    return n;
}

OPJ_OFF_T opj_mem_skip(OPJ_OFF_T n, void* user) {
    auto* m = static_cast<OpjMemory*>(user);
    m->pos = size_t(OPJ_OFF_T(m->pos) + n);
    return n;
}

OPJ_BOOL opj_mem_seek(OPJ_OFF_T n, void* user) {
    static_cast<OpjMemory*>(user)->pos = size_t(n);
    return OPJ_TRUE;
}

opj_stream_t* opj_mem_stream(OpjMemory& m, bool input) {
    opj_stream_t* st = opj_stream_create(1 << 20, input ? OPJ_TRUE : OPJ_FALSE);
    if (!st) throw std::runtime_error("openjpeg: cannot create a stream");
    opj_stream_set_user_data(st, &m, nullptr);
    if (input) {
        opj_stream_set_read_function(st, opj_mem_read);
        opj_stream_set_user_data_length(st, m.size);
    } else {
        opj_stream_set_write_function(st, opj_mem_write);
    }
    opj_stream_set_skip_function(st, opj_mem_skip);
    opj_stream_set_seek_function(st, opj_mem_seek);
    return st;
}

Peer openjpeg_peer() {
    Peer p;
    p.name = "openjpeg";
    p.encode = [](const Dataset& d, Streams& s) {
        const size_t slice = size_t(d.width) * size_t(d.height);
        s.resize(size_t(d.slices));
        for (int k = 0; k < d.slices; ++k) {
            opj_cparameters_t params;
            opj_set_default_encoder_parameters(&params);
            params.tcp_numlayers = 1;
            params.tcp_rates[0] = 0;  // lossless
            params.cp_disto_alloc = 1;
            params.irreversible = 0;  // reversible 5/3
            opj_image_cmptparm_t cp;
            std::memset(&cp, 0, sizeof cp);
            cp.dx = cp.dy = 1;
            cp.w = OPJ_UINT32(d.width);
            cp.h = OPJ_UINT32(d.height);
            cp.prec = OPJ_UINT32(d.bits);
            cp.sgnd = 0;
            opj_image_t* img = opj_image_create(1, &cp, OPJ_CLRSPC_GRAY);
            img->x1 = OPJ_UINT32(d.width);
            img->y1 = OPJ_UINT32(d.height);
            const uint16_t* src = d.shifted.data() + size_t(k) * slice;
            for (size_t i = 0; i < slice; ++i) img->comps[0].data[i] = src[i];
            opj_codec_t* codec = opj_create_compress(OPJ_CODEC_J2K);
            s[size_t(k)].clear();
            OpjMemory mem;
            mem.out = &s[size_t(k)];
            opj_stream_t* st = opj_mem_stream(mem, false);
            const bool ok = opj_setup_encoder(codec, &params, img) &&
                            opj_start_compress(codec, img, st) && opj_encode(codec, st) &&
                            opj_end_compress(codec, st);
            opj_stream_destroy(st);
            opj_destroy_codec(codec);
            opj_image_destroy(img);
            if (!ok) throw std::runtime_error("openjpeg: encoding failed");
        }
    };
    p.decode = [](const Dataset& d, const Streams& s, uint16_t* out) {
        const size_t slice = size_t(d.width) * size_t(d.height);
        for (int k = 0; k < d.slices; ++k) {
            opj_dparameters_t params;
            opj_set_default_decoder_parameters(&params);
            opj_codec_t* codec = opj_create_decompress(OPJ_CODEC_J2K);
            OpjMemory mem;
            mem.in = s[size_t(k)].data();
            mem.size = s[size_t(k)].size();
            opj_stream_t* st = opj_mem_stream(mem, true);
            opj_image_t* img = nullptr;
            bool ok = opj_setup_decoder(codec, &params) && opj_read_header(st, codec, &img) &&
                      opj_decode(codec, st, img) && opj_end_decompress(codec, st);
            ok = ok && img->numcomps == 1 && img->comps[0].w == OPJ_UINT32(d.width) &&
                 img->comps[0].h == OPJ_UINT32(d.height);
            if (ok) {
                uint16_t* dst = out + size_t(k) * slice;
                for (size_t i = 0; i < slice; ++i) dst[i] = uint16_t(img->comps[0].data[i]);
            }
            if (img) opj_image_destroy(img);
            opj_stream_destroy(st);
            opj_destroy_codec(codec);
            if (!ok) throw std::runtime_error("openjpeg: decoding failed");
        }
    };
    return p;
}
#endif

std::vector<Peer> peers() {
    std::vector<Peer> list;
#if FATHOM_HAVE_ZSTD
    list.push_back(zstd_peer(3));
    list.push_back(zstd_peer(19));
#endif
#if FATHOM_HAVE_CHARLS
    list.push_back(charls_peer());
#endif
#if FATHOM_HAVE_OPENJPH
    list.push_back(openjph_peer());
#endif
#if FATHOM_HAVE_OPENJPEG
    list.push_back(openjpeg_peer());
#endif
    return list;
}

void register_all() {
    static const std::vector<Peer> peer_list = peers();
    auto add = [](const std::string& bench_name, auto&& fn) {
        benchmark::RegisterBenchmark(bench_name.c_str(), fn)
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
    };
    for (const std::string ds : {"lidc", "totalseg", "phantom"}) {
        for (int t : {1, 2}) {
            const std::string th = "/threads:" + std::to_string(t);
            add(ds + "/fathom/encode" + th, [ds, t](benchmark::State& s) { fathom_encode(s, ds, t); });
            add(ds + "/fathom/decode" + th, [ds, t](benchmark::State& s) { fathom_decode(s, ds, t); });
        }
        add(ds + "/fathom/block_encode/threads:1",
            [ds](benchmark::State& s) { fathom_block_encode(s, ds); });
        for (int n : fathom::kBlockLevels)
            add(ds + "/fathom/level:" + std::to_string(n) + "/decode",
                [ds, n](benchmark::State& s) { fathom_level_decode(s, ds, n); });
        for (const Peer& p : peer_list) {
            add(ds + "/" + p.name + "/encode", [ds, &p](benchmark::State& s) { peer_encode(s, ds, p); });
            add(ds + "/" + p.name + "/decode", [ds, &p](benchmark::State& s) { peer_decode(s, ds, p); });
        }
    }
}

void add_context() {
    std::string found = "fathom";
    for (const Peer& p : peers()) found += " " + p.name;
    benchmark::AddCustomContext("codecs", found);
    benchmark::AddCustomContext("data_root", fathom::bench::data_root());
#if FATHOM_HAVE_ZSTD
    benchmark::AddCustomContext("zstd", ZSTD_versionString());
#endif
#if FATHOM_HAVE_CHARLS
    benchmark::AddCustomContext("charls", charls_get_version_string());
#endif
#if FATHOM_HAVE_OPENJPEG
    benchmark::AddCustomContext("openjpeg", opj_version());
#endif
}

}  // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    add_context();
    register_all();
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    std::error_code ec;
    fs::remove_all(scratch_dir(), ec);
    return 0;
}
