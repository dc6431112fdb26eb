#pragma once
// The ranks of a distributed run (MPI_COMM_WORLD) as the distributed step needs them: sums that give
// the same bits on every rank, a maximum, neighbour exchanges of plain records and a gather on rank 0.
// The rest of the project never sees MPI: it gets a RankComm, or nothing on one process.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <type_traits>
#include <vector>

namespace gg {

// Starts MPI for the lifetime of the object (MPI_Init_thread, funneled: only the main thread of
// each rank calls MPI; TBB's workers never do) and ends it (MPI_Finalize).
class MpiSession {
 public:
  MpiSession();
  ~MpiSession();
  MpiSession(const MpiSession &) = delete;
  MpiSession &operator=(const MpiSession &) = delete;
  // True when the process was started by mpirun / mpiexec (its environment says so); a plain
  // `gasgrain run` then never initialises MPI.
  static bool launchedByMpirun();
};

class RankComm {
 public:
  RankComm();  // MPI_COMM_WORLD; MPI must be initialised
  int rank() const { return rank_; }
  int size() const { return size_; }

  // Replaces each value by its sum over the ranks, added in rank order: the same bits on every
  // rank and in every run on this many ranks (an MPI_Allreduce may add in any order).
  void sum(std::span<double> values) const;
  double sum(double value) const;
  double max(double value) const;  // exact in any order
  int64_t sum(int64_t value) const;

  // Sends `send` to rank `to` and receives what rank `from` sends (-1: none on that side). T is a
  // plain record (trivially copyable). Every rank calls it with the same tag at the same point.
  template <class T>
  std::vector<T> exchange(int to, std::span<const T> send, int from, int tag) const {
    static_assert(std::is_trivially_copyable_v<T>);
    return fromBytes<T>(exchangeBytes(to, std::as_bytes(send), from, tag));
  }
  // Every rank's records on rank 0, in rank order (the other ranks get an empty vector).
  template <class T>
  std::vector<T> gather(std::span<const T> send) const {
    static_assert(std::is_trivially_copyable_v<T>);
    return fromBytes<T>(gatherBytes(std::as_bytes(send)));
  }
  // Every rank's records on every rank, in rank order (counts may differ between ranks).
  template <class T>
  std::vector<T> allGather(std::span<const T> send) const {
    static_assert(std::is_trivially_copyable_v<T>);
    return fromBytes<T>(allGatherBytes(std::as_bytes(send)));
  }
  void barrier() const;
  // Ends every rank of the run (MPI_Abort): for a failure on one rank that the others, waiting in
  // an exchange, cannot see.
  [[noreturn]] void abort(int code) const;

  // Messages and bytes sent by this rank through exchange() since the start (for docs/SCALING.md).
  uint64_t messagesSent() const { return messages_; }
  uint64_t bytesSent() const { return bytes_; }

 private:
  template <class T>
  static std::vector<T> fromBytes(const std::vector<std::byte> &got) {
    std::vector<T> out(got.size() / sizeof(T));
    if (!out.empty()) std::memcpy(out.data(), got.data(), out.size() * sizeof(T));
    return out;
  }
  std::vector<std::byte> exchangeBytes(int to, std::span<const std::byte> send, int from, int tag) const;
  std::vector<std::byte> gatherBytes(std::span<const std::byte> send) const;
  std::vector<std::byte> allGatherBytes(std::span<const std::byte> send) const;
  int rank_ = 0, size_ = 1;
  mutable uint64_t messages_ = 0, bytes_ = 0;
};

}  // namespace gg
