#pragma once
// Thin RAII layer over the HDF5 C API for the engine's own files (packings, snapshots). Internal to
// io/: nothing outside io/ includes <hdf5.h>. Every failure throws H5Failure with what
// was being done and the object's name; the HDF5 library's own error printing is switched off while
// one of our calls runs (ErrorSilencer).
#include <hdf5.h>

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace gg::h5 {

struct H5Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Turns HDF5's automatic error stack printing off for its lifetime, then restores it.
class ErrorSilencer {
 public:
  ErrorSilencer();
  ~ErrorSilencer();
  ErrorSilencer(const ErrorSilencer &) = delete;
  ErrorSilencer &operator=(const ErrorSilencer &) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void *data_ = nullptr;
};

// An owned hid_t closed with the matching H5?close.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), close_(closer) {}
  ~Handle() { reset(); }
  Handle(Handle &&o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Handle &operator=(Handle &&o) noexcept;
  Handle(const Handle &) = delete;
  Handle &operator=(const Handle &) = delete;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();
  // Closes now and reports a failure to close (flushing a file can fail).
  void close(const std::string &what);

 private:
  hid_t id_ = -1;
  Closer close_ = nullptr;
};

Handle createFile(const std::string &path);      // truncates
Handle openFileReadOnly(const std::string &path);
Handle createGroup(hid_t loc, const std::string &name);
Handle openGroup(hid_t loc, const std::string &name);
bool exists(hid_t loc, const std::string &name);  // a link of that name in loc
bool hasAttribute(hid_t obj, const std::string &name);

// 1-D and 2-D datasets of native types (double, uint32_t, int32_t).
void writeDataset(hid_t loc, const std::string &name, std::span<const double> data);
void writeDataset(hid_t loc, const std::string &name, std::span<const uint32_t> data);
void writeDataset(hid_t loc, const std::string &name, std::span<const int32_t> data);
void writeDataset2D(hid_t loc, const std::string &name, std::span<const double> data, hsize_t rows, hsize_t cols);
// Reads a 1-D dataset; throws when it is missing, not 1-D or of a different class.
// One source of a 1-D virtual dataset: `count` elements of a dataset in `file`, a path relative to the virtual dataset's own file (HDF5 resolves it from that file's folder).
struct VirtualPart {
  std::string file;
  hsize_t count = 0;
};
// A 1-D HDF5 virtual dataset of T (double, uint32_t, int32_t) over dataset `source` (its path in
// each part's file) of `parts`, one after another; where
// a source cannot be opened a reader gets the fill value (NaN, the largest uint32, the smallest int32).
template <class T>
void writeVirtualDataset(hid_t loc, const std::string &name, const std::string &source, std::span<const VirtualPart> parts);
// The source files that dataset `name` maps, as stored (empty when it is an ordinary dataset).
std::vector<std::string> virtualSourceFiles(hid_t loc, const std::string &name);

std::vector<double> readDoubles(hid_t loc, const std::string &name);
std::vector<int32_t> readInt32(hid_t loc, const std::string &name);
std::vector<uint32_t> readUInt32(hid_t loc, const std::string &name);
// Reads a 2-D dataset of doubles and its shape [rows][cols].
std::vector<double> readDoubles2D(hid_t loc, const std::string &name, hsize_t &rows, hsize_t &cols);

// Scalar attributes.
void writeAttribute(hid_t obj, const std::string &name, double v);
void writeAttribute(hid_t obj, const std::string &name, int64_t v);
void writeAttribute(hid_t obj, const std::string &name, uint64_t v);
void writeAttribute(hid_t obj, const std::string &name, const std::string &v);
double readAttributeDouble(hid_t obj, const std::string &name);
int64_t readAttributeInt(hid_t obj, const std::string &name);
uint64_t readAttributeUInt(hid_t obj, const std::string &name);
std::string readAttributeString(hid_t obj, const std::string &name);

}  // namespace gg::h5
