#include "parallel/rank_comm.hpp"

#include <mpi.h>

#include <cstdlib>
#include <stdexcept>

#include "solvers/pressure/petsc_solver.hpp"

namespace gg {

MpiSession::MpiSession() {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
}

MpiSession::~MpiSession() {
  petscFinalizeIfInitialized();  // PETSc (gas.solver = "petsc") must end before MPI does
  MPI_Finalize();
}

bool MpiSession::launchedByMpirun() {
  for (const char *v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

RankComm::RankComm() {
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

void RankComm::sum(std::span<double> values) const {
  if (size_ == 1 || values.empty()) return;
  const int n = static_cast<int>(values.size());
  if (n < 4096 * size_) {
    // Short: every rank's values to every rank (size x n doubles each), added where they arrive.
    std::vector<double> all(static_cast<std::size_t>(n) * size_);
    MPI_Allgather(values.data(), n, MPI_DOUBLE, all.data(), n, MPI_DOUBLE, MPI_COMM_WORLD);
    for (int k = 0; k < n; ++k) {
      double s = all[k];
      for (int r = 1; r < size_; ++r) s += all[static_cast<std::size_t>(r) * n + k];
      values[k] = s;
    }
    return;
  }
  // Long (the smoothing's node sums): rank r adds up chunk r from all ranks, in rank order, and the
  // chunks are gathered back: ~2 n doubles per rank instead of size x n, the same bits.
  std::vector<int> off(size_ + 1), len(size_);
  for (int r = 0; r <= size_; ++r) off[r] = static_cast<int>(static_cast<int64_t>(n) * r / size_);
  for (int r = 0; r < size_; ++r) len[r] = off[r + 1] - off[r];
  const int mine = len[rank_];
  std::vector<int> rcounts(size_, mine), rdispls(size_);
  for (int q = 0; q < size_; ++q) rdispls[q] = q * mine;
  std::vector<double> got(static_cast<std::size_t>(mine) * size_), chunk(mine);
  MPI_Alltoallv(values.data(), len.data(), off.data(), MPI_DOUBLE, got.data(), rcounts.data(), rdispls.data(),
                MPI_DOUBLE, MPI_COMM_WORLD);
  for (int k = 0; k < mine; ++k) {
    double s = got[k];
    for (int q = 1; q < size_; ++q) s += got[static_cast<std::size_t>(q) * mine + k];
    chunk[k] = s;
  }
  MPI_Allgatherv(chunk.data(), mine, MPI_DOUBLE, values.data(), len.data(), off.data(), MPI_DOUBLE, MPI_COMM_WORLD);
}

double RankComm::sum(double value) const {
  sum(std::span<double>(&value, 1));
  return value;
}

double RankComm::max(double value) const {
  double out = value;
  MPI_Allreduce(&value, &out, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return out;
}

int64_t RankComm::sum(int64_t value) const {
  int64_t out = value;
  MPI_Allreduce(&value, &out, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);  // integers: exact in any order
  return out;
}

std::vector<std::byte> RankComm::exchangeBytes(int to, std::span<const std::byte> send, int from, int tag) const {
  // Sizes first, then the records: both with MPI_Sendrecv, so that a ring of exchanges cannot deadlock.
  const int tag_size = 2 * tag, tag_data = 2 * tag + 1;
  uint64_t n_send = send.size(), n_recv = 0;
  const int dst = to >= 0 ? to : MPI_PROC_NULL, src = from >= 0 ? from : MPI_PROC_NULL;
  MPI_Sendrecv(&n_send, 1, MPI_UINT64_T, dst, tag_size, &n_recv, 1, MPI_UINT64_T, src, tag_size, MPI_COMM_WORLD,
               MPI_STATUS_IGNORE);
  if (src == MPI_PROC_NULL) n_recv = 0;
  std::vector<std::byte> got(n_recv);
  if (n_send > static_cast<uint64_t>(INT32_MAX) || n_recv > static_cast<uint64_t>(INT32_MAX))
    throw std::runtime_error("rank exchange: a message over 2 GiB");
  MPI_Sendrecv(send.data(), static_cast<int>(n_send), MPI_BYTE, dst, tag_data, got.data(), static_cast<int>(n_recv),
               MPI_BYTE, src, tag_data, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  if (dst != MPI_PROC_NULL) {
    messages_ += 2;
    bytes_ += sizeof(uint64_t) + n_send;
  }
  return got;
}

std::vector<std::byte> RankComm::gatherBytes(std::span<const std::byte> send) const {
  const int n = static_cast<int>(send.size());
  std::vector<int> counts(rank_ == 0 ? size_ : 0), displs;
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::vector<std::byte> all;
  if (rank_ == 0) {
    displs.resize(size_);
    int64_t at = 0;
    for (int r = 0; r < size_; ++r) {
      displs[r] = static_cast<int>(at);
      at += counts[r];
    }
    if (at > INT32_MAX) throw std::runtime_error("rank gather: over 2 GiB on rank 0");
    all.resize(static_cast<std::size_t>(at));
  }
  MPI_Gatherv(send.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, 0, MPI_COMM_WORLD);
  return all;
}

std::vector<std::byte> RankComm::allGatherBytes(std::span<const std::byte> send) const {
  const int n = static_cast<int>(send.size());
  std::vector<int> counts(size_), displs(size_);
  MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  int64_t at = 0;
  for (int r = 0; r < size_; ++r) {
    displs[r] = static_cast<int>(at);
    at += counts[r];
  }
  if (at > INT32_MAX) throw std::runtime_error("rank all-gather: over 2 GiB");
  std::vector<std::byte> all(static_cast<std::size_t>(at));
  MPI_Allgatherv(send.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, MPI_COMM_WORLD);
  return all;
}

void RankComm::barrier() const { MPI_Barrier(MPI_COMM_WORLD); }

void RankComm::abort(int code) const {
  MPI_Abort(MPI_COMM_WORLD, code);
  std::abort();  // MPI_Abort does not return
}

}  // namespace gg
