// DICOM series: the checks that keep GDCM's assertions and allocations away from damaged
// slices, and the series read through ITK's GDCM reader. Part of the ITK module; with
// volume_itk.cpp the only translation units that see ITK or GDCM headers (see there).
#include "slice_positions_local.h"
#include "volume_itk_local.h"

#include <fathom/core/error.h>
#include <fathom/core/huge_pages.h>

#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmTrace.h>
#include <gdcmUIDs.h>
#include <itkGDCMImageIO.h>
#include <itkGDCMSeriesFileNames.h>
#include <itkImage.h>
#include <itkImageIOBase.h>
#include <itkImageSeriesReader.h>

#include <malloc.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace fathom::io {

namespace {

using IOComponent = itk::IOComponentEnum;

/// A DICOM value without its padding (trailing spaces, or a NUL for UIDs).
std::string unpadded(std::string text) {
    while (!text.empty() && (text.back() == ' ' || text.back() == '\0')) text.pop_back();
    return text;
}

/// What a decimal-string element holds: it is absent, present with no value (as a type 2
/// element may be), its `count` finite numbers, or anything else.
enum class Numbers { Absent, Empty, Valid, Malformed };

/// The `count` numbers of decimal-string element (group, elem) of ds into out; `text` (when
/// given) gets the element's value as written.
Numbers ds_field(const gdcm::DataSet& ds, uint16_t group, uint16_t elem, int count, double* out,
                 std::string* text_out = nullptr) {
    const gdcm::Tag tag(group, elem);
    if (!ds.FindDataElement(tag)) return Numbers::Absent;
    const gdcm::ByteValue* bv = ds.GetDataElement(tag).GetByteValue();
    if (!bv) return Numbers::Empty;
    const std::string text(bv->GetPointer(), bv->GetLength());
    if (text_out) *text_out = text;
    if (text.find_first_not_of(std::string(" \0", 2)) == std::string::npos) return Numbers::Empty;
    size_t at = 0;
    for (int i = 0; i < count; ++i) {
        const size_t end = std::min(text.find('\\', at), text.size());
        size_t b = at, e = end;
        while (b < e && (text[b] == ' ' || text[b] == '+')) ++b;
        while (e > b && (text[e - 1] == ' ' || text[e - 1] == '\0')) --e;
        const auto r = std::from_chars(text.data() + b, text.data() + e, out[i]);
        if (r.ec != std::errc() || r.ptr != text.data() + e || !std::isfinite(out[i]))
            return Numbers::Malformed;
        if (i + 1 < count && end == text.size()) return Numbers::Malformed;
        // No more values than the element's multiplicity (a second RescaleIntercept).
        if (i + 1 == count && end != text.size()) return Numbers::Malformed;
        at = end + 1;
    }
    return Numbers::Valid;
}

/// ds_field, true for its numbers; false when the element is absent. Throws CorruptData
/// naming slice `name` and the element when it is empty or holds anything but `count` finite
/// numbers (a reader would take a default for it: 1 mm, an unrotated slice at the origin, no
/// rescale), or (`positive`) a number that is not above 0.
bool slice_numbers(const gdcm::DataSet& ds, const std::string& dir, const std::string& name,
                   uint16_t group, uint16_t elem, const char* field, int count, double* out,
                   bool positive = false) {
    std::string text;
    const Numbers got = ds_field(ds, group, elem, count, out, &text);
    // Empty counts as damaged: these are type 1 elements (a value is required) in every image
    // module that has them; ITK took a default for an empty one.
    if (got == Numbers::Absent) return false;
    bool ok = got == Numbers::Valid;
    for (int i = 0; i < count && ok && positive; ++i) ok = out[i] > 0;
    text = unpadded(text);
    const std::string want = (count == 1 ? std::string("a") : std::to_string(count)) +
                             (positive ? " positive number" : " finite number") +
                             (count == 1 ? "" : "s");
    FATHOM_THROW_IF(!ok, CorruptData,
                    "%s: slice %s has %s (%04x,%04x) '%s', not %s: the file is damaged; "
                    "restore it or remove it from the folder",
                    dir.c_str(), name.c_str(), field, unsigned(group), unsigned(elem),
                    text.substr(0, 64).c_str(), want.c_str());
    return true;
}

/// Refuses slice `name` for a SamplesPerPixel (0028,0002) that GDCM's folder scan would assert
/// on (an abort): 0, 2 or above 4; and for colour (3 or 4), which fathom does not render.
void refuse_samples_per_pixel(const std::string& dir, const std::string& name, unsigned samples) {
    FATHOM_THROW_IF(samples == 3 || samples == 4, Unsupported,
                    "%s: slice %s has %u samples per pixel (colour); fathom renders grayscale "
                    "(one sample) images only",
                    dir.c_str(), name.c_str(), samples);
    FATHOM_THROW_IF(samples != 1, CorruptData,
                    "%s: slice %s: field SamplesPerPixel is %u; a DICOM image has 1, 3 or 4: the "
                    "file is corrupt: restore it from the study, or remove it",
                    dir.c_str(), name.c_str(), samples);
}

/// Refuses, by file and element, a DICOM file whose file meta information (group 0002, after
/// the 128-byte preamble and "DICM") does not parse: a value representation that is none, an
/// undefined length, or a value past the file's end; and one whose data set has a top-level
/// element longer than the file, or a SamplesPerPixel refuse_samples_per_pixel refuses. Debian's
/// GDCM asserts on these (an abort, not an error) while it scans the folder, so they are
/// checked before it reads the file. Returns whether SamplesPerPixel was met (not in files
/// without the "DICM" mark, in big-endian or deflated data sets, or past an element of
/// undefined length: their lengths are left to GDCM, their SamplesPerPixel to
/// check_dicom_samples).
bool check_dicom_header(const std::string& dir, const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::string head(1 << 16, '\0');
    in.read(head.data(), std::streamsize(head.size()));
    head.resize(size_t(in.gcount()));
    if (head.size() < 132 || head.compare(128, 4, "DICM") != 0) return false;
    std::error_code ec;
    const uint64_t size = fs::file_size(file, ec);
    if (ec) return false;
    const std::string name = file.filename().string();
    auto u16 = [&](size_t at) {
        return unsigned(uint8_t(head[at])) | unsigned(uint8_t(head[at + 1])) << 8;
    };
    static const char* const kVrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL",
                                       "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV", "OW",
                                       "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC",
                                       "UI", "UL", "UN", "UR", "US", "UT", "UV"};
    static const char* const kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW",
                                        "SQ", "UC", "UN", "UR", "UT", "UV"};
    std::string syntax;      // TransferSyntaxUID
    uint64_t data_at = 132;  // where the data set starts
    for (size_t at = 132; at + 8 <= head.size() && u16(at) == 0x0002;) {
        const unsigned elem = u16(at + 2);
        const std::string vr = head.substr(at + 4, 2);
        bool known = false, is_long = false;
        for (const char* v : kVrs) known = known || vr == v;
        for (const char* v : kLong) is_long = is_long || vr == v;
        FATHOM_THROW_IF(!known, CorruptData,
                        "%s: slice %s: file meta element (0002,%04X) has no valid value "
                        "representation; the file is corrupt: restore it from the study, or "
                        "remove it",
                        dir.c_str(), name.c_str(), elem);
        uint64_t length = u16(at + 6);
        if (is_long) {
            FATHOM_THROW_IF(at + 12 > head.size(), CorruptData,
                            "%s: slice %s: file meta element (0002,%04X) is cut short; the file is "
                            "truncated or corrupt",
                            dir.c_str(), name.c_str(), elem);
            length = uint64_t(u16(at + 8)) | uint64_t(u16(at + 10)) << 16;
            at += 12;
        } else {
            at += 8;
        }
        FATHOM_THROW_IF(length == 0xFFFFFFFFu || at + length > size, CorruptData,
                        "%s: slice %s: file meta element (0002,%04X) claims %llu bytes, past the "
                        "file's end; the file is truncated or corrupt: restore it from the study, "
                        "or remove it",
                        dir.c_str(), name.c_str(), elem, (unsigned long long)length);
        if (elem == 0x0010 && at + length <= head.size()) {
            syntax = unpadded(head.substr(at, size_t(length)));
        }
        data_at = at + size_t(length);
        at = data_at;
    }
    // The data set's top-level elements, up to the pixel data or the first of undefined length
    // (a sequence or encapsulated pixels, which GDCM parses item by item): a length past the
    // file's end made GDCM allocate and zero that many bytes (2.4 GB for one damaged slice,
    // ten seconds) before it found the file short. Big-endian and deflated data sets are left
    // to GDCM.
    if (syntax == "1.2.840.10008.1.2.2" || syntax == "1.2.840.10008.1.2.1.99") return false;
    const bool implicit = syntax == "1.2.840.10008.1.2";
    // Up to `n` bytes at offset `at`, from the first 64 KiB read above when they lie there.
    unsigned char e[12];
    auto read_at = [&](uint64_t at, size_t n) -> size_t {
        if (at + n <= head.size()) {
            std::memcpy(e, head.data() + at, n);
            return n;
        }
        in.clear();
        in.seekg(std::streamoff(at));
        in.read(reinterpret_cast<char*>(e), std::streamsize(n));
        return size_t(in.gcount());
    };
    auto u32 = [&](int i) {
        return uint64_t(e[i]) | uint64_t(e[i + 1]) << 8 | uint64_t(e[i + 2]) << 16 |
               uint64_t(e[i + 3]) << 24;
    };
    bool samples_seen = false;
    for (uint64_t at = data_at, n = 0; at + 8 <= size && n < 100000; ++n) {
        const size_t got = read_at(at, 12);
        if (got < 8) return samples_seen;
        const unsigned group = e[0] | e[1] << 8, elem = e[2] | e[3] << 8;
        uint64_t length = 0;
        if (implicit || group == 0xFFFE) {
            length = u32(4);
            at += 8;
        } else {
            const std::string vr(reinterpret_cast<const char*>(e + 4), 2);
            bool is_long = false;
            for (const char* v : kLong) is_long = is_long || vr == v;
            if (is_long) {
                if (got < 12) return samples_seen;
                length = u32(8);
                at += 12;
            } else {
                length = uint64_t(e[6]) | uint64_t(e[7]) << 8;
                at += 8;
            }
        }
        if (length == 0xFFFFFFFFu) return samples_seen;
        FATHOM_THROW_IF(at + length > size, CorruptData,
                        "%s: slice %s: element (%04X,%04X) claims %llu bytes, past the file's end; "
                        "the file is truncated or corrupt: restore it from the study, or remove it",
                        dir.c_str(), name.c_str(), group, elem, (unsigned long long)length);
        if (group == 0x0028 && elem == 0x0002 && length == 2 && read_at(at, 2) == 2) {
            refuse_samples_per_pixel(dir, name, unsigned(e[0] | e[1] << 8));
            samples_seen = true;
        }
        if (group == 0x7FE0 && elem == 0x0010) return samples_seen;
        at += length;
    }
    return samples_seen;
}

/// refuse_samples_per_pixel for a file check_dicom_header could not read it in, through GDCM,
/// reading the data set only up to that element. Files GDCM cannot parse are left to the
/// scan, which passes over them.
void check_dicom_samples(const std::string& dir, const fs::path& file) {
    gdcm::Reader r;
    r.SetFileName(file.c_str());
    if (!r.ReadUpToTag(gdcm::Tag(0x0028, 0x0003))) return;
    const gdcm::DataSet& ds = r.GetFile().GetDataSet();
    const gdcm::Tag tag(0x0028, 0x0002);
    if (!ds.FindDataElement(tag)) return;
    const gdcm::ByteValue* bv = ds.GetDataElement(tag).GetByteValue();
    if (!bv || bv->GetLength() < 2) return;
    uint16_t samples;
    std::memcpy(&samples, bv->GetPointer(), 2);
    refuse_samples_per_pixel(dir, file.filename().string(), samples);
}

/// Checks, before the series reader runs, what GDCM and ITK would let pass: each file's pixel
/// data element holds a whole frame (GDCM reads a truncated slice without complaint); every
/// slice has the first one's size and pixel spacing (ITK takes the first one's for all); the
/// slices share one orientation and their positions make an evenly spaced, unsheared stack
/// (check_slice_positions; `unread`: the folder's files outside the series, for its message).
/// Returns whether every file has the same pixel format and rescale (BitsAllocated,
/// BitsStored, PixelRepresentation, RescaleIntercept and RescaleSlope, as written), so that
/// GDCM rescales each into one type.
bool check_dicom_files(const std::string& dir, const std::vector<std::string>& files,
                       const std::vector<std::string>& unread) {
    // What every slice must share with the first: the reader takes the first one's frame (its
    // size and pixel spacing) for all, and rescales into one type only where `format` agrees.
    struct Frame {
        long rows = 0, cols = 0;
        bool spaced = false;  ///< PixelSpacing present
        double spacing[2] = {0, 0};
        std::string format;
    };
    Frame first;
    const std::string first_name = fs::path(files.front()).filename().string();
    bool same = true;
    // Positions and orientations, when every slice has them (ImagePositionPatient,
    // ImageOrientationPatient); without them the reader has no geometry to check.
    std::vector<detail::SlicePosition> slices;
    bool placed = true;
    for (const std::string& f : files) {
        gdcm::Reader r;
        r.SetFileName(f.c_str());
        const std::string name = fs::path(f).filename().string();
        FATHOM_THROW_IF(!r.Read(), CorruptData, "%s: slice %s is not a readable DICOM file",
                        dir.c_str(), name.c_str());
        const gdcm::DataSet& ds = r.GetFile().GetDataSet();
        auto us = [&](uint16_t elem) -> long {
            const gdcm::Tag tag(0x0028, elem);
            if (!ds.FindDataElement(tag)) return -1;
            const gdcm::ByteValue* bv = ds.GetDataElement(tag).GetByteValue();
            if (!bv || bv->GetLength() < 2) return -1;
            uint16_t v;
            std::memcpy(&v, bv->GetPointer(), 2);
            return v;
        };
        const long rows = us(0x0010), cols = us(0x0011), bits = us(0x0100);
        const gdcm::Tag pixel_tag(0x7fe0, 0x0010);
        FATHOM_THROW_IF(rows <= 0 || cols <= 0 || bits <= 0 || !ds.FindDataElement(pixel_tag),
                        CorruptData, "%s: slice %s lacks Rows, Columns, BitsAllocated or PixelData",
                        dir.c_str(), name.c_str());
        // GDCM's folder scan leaves out a slice of another BitsAllocated (a stack with a slice
        // missing, silently, at either end) and takes any PixelRepresentation but 0 as signed.
        const long stored = us(0x0101), high = us(0x0102), sign = us(0x0103);
        const char* bad = bits != 8 && bits != 16 && bits != 32 ? "BitsAllocated (0028,0100)"
                          : stored == 0 || stored > bits        ? "BitsStored (0028,0101)"
                          : high >= bits                        ? "HighBit (0028,0102)"
                          : sign > 1                            ? "PixelRepresentation (0028,0103)"
                                                                : nullptr;
        FATHOM_THROW_IF(bad, CorruptData,
                        "%s: slice %s has BitsAllocated %ld, BitsStored %ld, HighBit %ld, "
                        "PixelRepresentation %ld: %s is not a valid value (8, 16 or 32 bits "
                        "allocated, 1 to that many stored, a representation of 0 or 1): the "
                        "file is damaged; restore it or remove it from the folder",
                        dir.c_str(), name.c_str(), bits, stored, high, sign, bad);
        Frame frame;
        frame.rows = rows;
        frame.cols = cols;
        frame.spaced =
            slice_numbers(ds, dir, name, 0x0028, 0x0030, "PixelSpacing", 2, frame.spacing, true);
        double rescale;
        slice_numbers(ds, dir, name, 0x0028, 0x1052, "RescaleIntercept", 1, &rescale);
        if (slice_numbers(ds, dir, name, 0x0028, 0x1053, "RescaleSlope", 1, &rescale))
            FATHOM_THROW_IF(rescale == 0, CorruptData,
                            "%s: slice %s has RescaleSlope (0028,1053) 0, which maps every "
                            "pixel to one value: the file is damaged; restore it or remove it",
                            dir.c_str(), name.c_str());
        if (&f == &files.front()) first = frame;
        // Another size fails deep in ITK; another spacing would be read as the first one's.
        FATHOM_THROW_IF(rows != first.rows || cols != first.cols, CorruptData,
                        "%s: slice %s is %ld x %ld pixels where slice %s is %ld x %ld (Columns, "
                        "Rows); a volume needs slices of one size: read one series of one size",
                        dir.c_str(), name.c_str(), cols, rows, first_name.c_str(), first.cols,
                        first.rows);
        const auto apart = [](double a, double b) { return std::abs(a - b) > 1e-4 * std::abs(b); };
        FATHOM_THROW_IF(
            frame.spaced != first.spaced ||
                (frame.spaced && (apart(frame.spacing[0], first.spacing[0]) ||
                                  apart(frame.spacing[1], first.spacing[1]))),
            CorruptData,
            "%s: slice %s has another PixelSpacing than slice %s (%g x %g mm against "
            "%g x %g); a volume needs one pixel spacing: read one series of one spacing",
            dir.c_str(), name.c_str(), first_name.c_str(), frame.spacing[0], frame.spacing[1],
            first.spacing[0], first.spacing[1]);
        const gdcm::DataElement& pd = ds.GetDataElement(pixel_tag);
        if (const gdcm::ByteValue* bv = pd.GetByteValue()) {  // uncompressed
            const size_t need = size_t(rows) * size_t(cols) * size_t((bits + 7) / 8);
            std::error_code ec;
            const size_t file_bytes = size_t(fs::file_size(f, ec));
            FATHOM_THROW_IF(!ec && file_bytes < need, CorruptData,
                            "%s: slice %s has %zu bytes, less than one %ldx%ld frame; the file "
                            "is truncated",
                            dir.c_str(), name.c_str(), file_bytes, rows, cols);
            FATHOM_THROW_IF(bv->GetLength() < need, CorruptData,
                            "%s: slice %s has %u bytes of PixelData, %zu are needed; the file is "
                            "truncated",
                            dir.c_str(), name.c_str(), unsigned(bv->GetLength()), need);
        }
        std::string& format = frame.format;
        format = std::to_string(bits) + "|" + std::to_string(us(0x0101)) + "|" +
                 std::to_string(us(0x0103)) + "|";
        for (const uint16_t elem : {uint16_t(0x1052), uint16_t(0x1053)}) {
            const gdcm::Tag tag(0x0028, elem);
            const gdcm::ByteValue* bv =
                ds.FindDataElement(tag) ? ds.GetDataElement(tag).GetByteValue() : nullptr;
            format +=
                (bv ? std::string(bv->GetPointer(), bv->GetLength()) : std::string("-")) + "|";
        }
        if (&f == &files.front()) first.format = format;
        same = same && format == first.format;
        detail::SlicePosition slice;
        slice.name = name;
        // Both checked first, so that a damaged one is refused whichever the other is.
        const bool position =
            slice_numbers(ds, dir, name, 0x0020, 0x0032, "ImagePositionPatient", 3, slice.position);
        const bool orientation = slice_numbers(ds, dir, name, 0x0020, 0x0037,
                                               "ImageOrientationPatient", 6, slice.orientation);
        // A slice without them among slices with them would leave the stack unchecked, and
        // the series reader would place the slices as best it can.
        FATHOM_THROW_IF(position != orientation, CorruptData,
                        "%s: slice %s has %s but not %s: the file is damaged; restore it or "
                        "remove it from the folder",
                        dir.c_str(), name.c_str(),
                        position ? "ImagePositionPatient" : "ImageOrientationPatient",
                        position ? "ImageOrientationPatient" : "ImagePositionPatient");
        FATHOM_THROW_IF(&f != &files.front() && position != placed, CorruptData,
                        "%s: slice %s %s ImagePositionPatient where slice %s %s: the slices of "
                        "a series must all say where they lie; restore the damaged one or "
                        "remove it from the folder",
                        dir.c_str(), name.c_str(), position ? "has" : "lacks", first_name.c_str(),
                        placed ? "has it" : "lacks it");
        placed = position;
        if (placed) slices.push_back(std::move(slice));
    }
    if (placed) detail::check_slice_positions(dir, slices, unread);
    return same;
}

/// Throws CorruptData naming the first of `files` whose pixel data GDCM cannot decode on its
/// own (a truncated or corrupt compressed stream: the length check of check_dicom_files holds
/// only for uncompressed data); returns when each one decodes. For the message when the series
/// reader fails, which names no file.
void refuse_undecodable_slice(const std::string& dir, const std::vector<std::string>& files) {
    std::vector<char> pixels;
    for (const std::string& f : files) {
        gdcm::ImageReader r;
        r.SetFileName(f.c_str());
        bool ok = r.Read();
        std::string syntax = "unreadable";
        if (ok) {
            const gdcm::Image& img = r.GetImage();
            const char* uid = gdcm::TransferSyntax::GetTSString(img.GetTransferSyntax());
            gdcm::UIDs named;
            syntax = named.SetFromUID(uid) && named.GetName()
                         ? std::string(named.GetName()) + ", " + uid
                         : std::string(uid);
            pixels.resize(img.GetBufferLength());
            ok = img.GetBuffer(pixels.data());
        }
        FATHOM_THROW_IF(!ok, CorruptData,
                        "%s: slice %s: its pixel data (%s) cannot be decoded: the file is "
                        "truncated or corrupt; restore it from the study, or remove it",
                        dir.c_str(), fs::path(f).filename().string().c_str(), syntax.c_str());
    }
}

/// A single slice's extent along its normal: its SliceThickness (0018,0050) where that is a
/// number in (0, 1000] mm, else 0. A series of one slice has no neighbour to take a spacing
/// from, and ITK gives it 1 mm whatever the slice's thickness.
double single_slice_thickness(const std::string& file) {
    gdcm::Reader r;
    r.SetFileName(file.c_str());
    if (!r.ReadUpToTag(gdcm::Tag(0x0018, 0x0051))) return 0;
    double t = 0;
    if (ds_field(r.GetFile().GetDataSet(), 0x0018, 0x0050, 1, &t) != Numbers::Valid) return 0;
    return t > 0 && t <= 1000 ? t : 0;
}

/// The series read by ITK into pixels of type P (what GDCM rescaled them into, or float), as a
/// volume of the stored integers where the rescale undoes exactly.
template <class P>
Volume read_series_as(const std::string& dir, const std::string& uid,
                      const std::vector<std::string>& files, itk::GDCMImageIO* io) {
    using ImageType = itk::Image<P, 3>;
    auto reader = itk::ImageSeriesReader<ImageType>::New();
    reader->SetImageIO(io);
    reader->SetFileNames(files);
    // The reader reports progress 0 right after allocating its output (the whole series) and
    // before copying the first slice in: advised for huge pages then, the buffer faults in
    // 2 MiB at a time instead of 4 KiB (LIDC: 16 000 faults of about 9 us on the project's VM).
    bool advised = false;
    reader->AddObserver(itk::ProgressEvent(), [&](const itk::EventObject&) {
        ImageType* out = reader->GetOutput();
        if (advised || !out->GetBufferPointer()) return;
        advised = true;
        advise_huge_pages(out->GetBufferPointer(), out->GetPixelContainer()->Size() * sizeof(P));
    });
    try {
        reader->Update();
    } catch (const itk::ExceptionObject& e) {
        refuse_undecodable_slice(dir, files);
        FATHOM_THROW(CorruptData, "%s: cannot read DICOM series %s: %s", dir.c_str(), uid.c_str(),
                     itk_reason(e).c_str());
    }
    ImageType* img = reader->GetOutput();
    const auto size = img->GetLargestPossibleRegion().GetSize();
    VolumeGeometry g;
    for (int a = 0; a < 3; ++a) {
        g.dims[a] = int(size[unsigned(a)]);
        g.spacing[a] = img->GetSpacing()[unsigned(a)];
        g.origin[a] = img->GetOrigin()[unsigned(a)];
    }
    if (g.dims.z == 1 && files.size() == 1) {
        const double thickness = single_slice_thickness(files.front());
        if (thickness > 0) g.spacing.z = thickness;
    }
    if (g.dims.z == 1 && !(g.spacing.z > 0)) g.spacing.z = 1;
    const auto& d = img->GetDirection();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) g.direction(r, c) = d[unsigned(r)][unsigned(c)];
    g.validate(dir);
    return from_physical(dir, g, img->GetBufferPointer(),
                         Rescale{io->GetRescaleSlope(), io->GetRescaleIntercept()});
}

/// While a DICOM series is read: GDCM and ITK allocate and free a few slice-sized buffers per
/// file, and glibc's default trims the top of the heap after each, so every slice faults its
/// pages in again (LIDC's 129 slices: 1057 brk calls, 112 000 page faults, half the read's
/// time in the kernel). Freed memory stays in the heap for the read; afterwards it is given
/// back and glibc's default thresholds (128 KiB) are set again.
class KeepHeapForSlices {
  public:
    KeepHeapForSlices() {
        mallopt(M_MMAP_THRESHOLD, 64 << 20);
        mallopt(M_TRIM_THRESHOLD, 256 << 20);
        mallopt(M_TOP_PAD, 64 << 20);
    }
    ~KeepHeapForSlices() {
        mallopt(M_TOP_PAD, 128 << 10);
        mallopt(M_TRIM_THRESHOLD, 128 << 10);
        mallopt(M_MMAP_THRESHOLD, 128 << 10);
        malloc_trim(0);
    }
    KeepHeapForSlices(const KeepHeapForSlices&) = delete;
    KeepHeapForSlices& operator=(const KeepHeapForSlices&) = delete;
};

/// Throws CorruptData for a file of the folder (in `scan_dir`, unwrapped when `gz`) that the
/// series scan left out although it belongs to series `uid`: GDCM's scanner drops a slice it
/// cannot take as an image, and a stack missing its end slice shows no gap.
void refuse_dropped_slices(const std::string& dir, const std::string& scan_dir,
                           const std::string& uid, const std::vector<std::string>& unread,
                           bool gz) {
    for (const std::string& original : unread) {
        std::string name = original;
        if (gz && ends_with(lower(name), ".gz")) name.resize(name.size() - 3);
        gdcm::Reader r;
        r.SetFileName((fs::path(scan_dir) / name).c_str());
        const gdcm::Tag series(0x0020, 0x000e);
        if (!r.ReadUpToTag(series)) continue;  // not DICOM: a README, a DICOMDIR's notes
        const gdcm::DataSet& ds = r.GetFile().GetDataSet();
        if (!ds.FindDataElement(series)) continue;
        const gdcm::ByteValue* bv = ds.GetDataElement(series).GetByteValue();
        if (!bv) continue;
        FATHOM_THROW_IF(unpadded(std::string(bv->GetPointer(), bv->GetLength())) == uid,
                        CorruptData,
                        "%s: %s belongs to series %s but cannot be read as one of its slices: "
                        "the file is damaged; restore it or remove it from the folder",
                        dir.c_str(), original.c_str(), uid.c_str());
    }
}

}  // namespace

Volume read_dicom_series(const std::string& dir, const std::string& series_uid) {
    const KeepHeapForSlices heap;
    // GDCM's own error and warning lines (source file, line, function) would come before
    // fathom's one message; what they say is in that message.
    gdcm::Trace::SetError(false);
    gdcm::Trace::SetWarning(false);
    std::vector<fs::path> entries;
    bool any_gz = false;
    for (const auto& e : fs::directory_iterator(dir)) {
        if (!e.is_regular_file()) continue;
        entries.push_back(e.path());
        any_gz = any_gz || ends_with(lower(e.path().filename().string()), ".gz");
    }
    FATHOM_THROW_IF(entries.empty(), CorruptData, "%s: the folder holds no files", dir.c_str());

    std::string scan_dir = dir;
    if (any_gz) {
        const fs::path unwrapped = host_temp_dir("gzip-wrapped DICOM files");
        for (const auto& p : entries) {
            const std::string name = p.filename().string();
            if (ends_with(lower(name), ".gz"))
                gunzip_file(p, unwrapped / name.substr(0, name.size() - 3));
            else
                fs::copy_file(p, unwrapped / name);
        }
        scan_dir = unwrapped.string();
    }

    for (const auto& e : fs::directory_iterator(scan_dir))
        if (e.is_regular_file() && !check_dicom_header(dir, e.path()))
            check_dicom_samples(dir, e.path());
    auto names = itk::GDCMSeriesFileNames::New();
    names->SetUseSeriesDetails(false);
    names->SetGlobalWarningDisplay(false);
    std::vector<std::string> uids;
    try {
        names->SetDirectory(scan_dir);
        uids = names->GetSeriesUIDs();
    } catch (const itk::ExceptionObject& e) {
        FATHOM_THROW(CorruptData, "%s: cannot scan the DICOM folder: %s", dir.c_str(),
                     itk_reason(e).c_str());
    }
    FATHOM_THROW_IF(uids.empty(), CorruptData, "%s: no readable DICOM image series in the folder",
                    dir.c_str());
    std::string uid = series_uid;
    if (uid.empty()) {
        if (uids.size() > 1) {
            std::string list;
            for (const auto& u : uids) list += "\n  " + u;
            FATHOM_THROW(InvalidArgument,
                         "%s: the folder holds %zu series; pick one with --series UID:%s",
                         dir.c_str(), uids.size(), list.c_str());
        }
        uid = uids.front();
    } else {
        FATHOM_THROW_IF(std::find(uids.begin(), uids.end(), uid) == uids.end(), InvalidArgument,
                        "%s: no series with UID %s in the folder", dir.c_str(), uid.c_str());
    }
    // GDCMSeriesFileNames orders the files by ImagePositionPatient projected on the slice
    // normal (gdcm::IPPSorter); file names and SliceLocation are not trusted.
    const std::vector<std::string> files = names->GetFileNames(uid);
    FATHOM_THROW_IF(files.empty(), CorruptData, "%s: series %s has no files", dir.c_str(),
                    uid.c_str());

    // The folder's files that are not slices of this series (unreadable, or of other series),
    // named when the slices' positions show a gap.
    std::vector<std::string> unread;
    {
        std::vector<std::string> in_series;
        for (const std::string& f : files) in_series.push_back(fs::path(f).filename().string());
        std::sort(in_series.begin(), in_series.end());
        for (const auto& p : entries) {
            std::string name = p.filename().string();
            if (any_gz && ends_with(lower(name), ".gz")) name = name.substr(0, name.size() - 3);
            if (!std::binary_search(in_series.begin(), in_series.end(), name))
                unread.push_back(p.filename().string());
        }
        std::sort(unread.begin(), unread.end());
    }
    refuse_dropped_slices(dir, scan_dir, uid, unread, any_gz);
    const bool same_format = check_dicom_files(dir, files, unread);

    auto io = itk::GDCMImageIO::New();
    IOComponent type = IOComponent::FLOAT;
    try {
        // Check the geometry from the first slice before committing memory to the series.
        io->SetFileName(files.front());
        io->ReadImageInformation();
        VolumeGeometry g0;
        g0.dims = {int(io->GetDimensions(0)), int(io->GetDimensions(1)), int(files.size())};
        // GDCM rescales into an integer type where slope and intercept allow, else into
        // doubles. Read the integers as they are (half the memory of floats, no conversion)
        // when every slice shares the first one's pixel format and rescale; otherwise as floats.
        if (same_format && io->GetNumberOfComponents() == 1) type = io->GetComponentType();
        check_allocation(dir, g0, 4, 0);
    } catch (const itk::ExceptionObject& e) {
        FATHOM_THROW(CorruptData, "%s: cannot read DICOM series %s: %s", dir.c_str(), uid.c_str(),
                     itk_reason(e).c_str());
    }
    Volume vol = [&] {
        switch (type) {
            case IOComponent::UCHAR:
                return read_series_as<uint8_t>(dir, uid, files, io);
            case IOComponent::CHAR:
                return read_series_as<int8_t>(dir, uid, files, io);
            case IOComponent::USHORT:
                return read_series_as<uint16_t>(dir, uid, files, io);
            case IOComponent::SHORT:
                return read_series_as<int16_t>(dir, uid, files, io);
            default:
                return read_series_as<float>(dir, uid, files, io);
        }
    }();
    std::string modality;
    io->GetValueFromTag("0008|0060", modality);
    while (!modality.empty() && modality.back() == ' ') modality.pop_back();
    vol.modality = modality.empty() ? "OT" : modality;
    vol.units = vol.modality == "CT" ? "HU" : "";
    return vol;
}

}  // namespace fathom::io
