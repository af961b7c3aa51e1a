#include "imaging/image_buffer.h"

#include <sys/mman.h>

#include <cstdlib>
#include <cstring>
#include <new>

namespace fringe {
namespace {

constexpr size_t kHugePageBytes = size_t{2} << 20;
constexpr size_t kLargeBytes = size_t{4} << 20;

// Follows OpenCV's StdMatAllocator (modules/core/src/matrix.cpp) for the bookkeeping; only the
// allocation itself differs.
class HugePageMatAllocator : public cv::MatAllocator {
 public:
  cv::UMatData* allocate(int dims,
                         const int* sizes,
                         int type,
                         void* data0,
                         size_t* step,
                         cv::AccessFlag /*flags*/,
                         cv::UMatUsageFlags /*usage*/) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      if (step) {
        if (data0 && step[i] != cv::Mat::AUTO_STEP) {
          CV_Assert(total <= step[i]);
          total = step[i];
        } else {
          step[i] = total;
        }
      }
      total *= static_cast<size_t>(sizes[i]);
    }
    uchar* data = static_cast<uchar*>(data0);
    if (data == nullptr)
      data =
          total >= kLargeBytes ? AllocateLarge(total) : static_cast<uchar*>(cv::fastMalloc(total));
    cv::UMatData* u = new cv::UMatData(this);
    u->data = u->origdata = data;
    u->size = total;
    if (data0) u->flags |= cv::UMatData::USER_ALLOCATED;
    return u;
  }

  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override {
    return u != nullptr;
  }

  void deallocate(cv::UMatData* u) const override {
    if (u == nullptr) return;
    CV_Assert(u->urefcount == 0 && u->refcount == 0);
    if (!(u->flags & cv::UMatData::USER_ALLOCATED)) {
      if (u->size >= kLargeBytes) {
        std::free(u->origdata);
      } else {
        cv::fastFree(u->origdata);
      }
      u->origdata = nullptr;
    }
    delete u;
  }

 private:
  static uchar* AllocateLarge(size_t bytes) {
    const size_t rounded = (bytes + kHugePageBytes - 1) / kHugePageBytes * kHugePageBytes;
    void* p = std::aligned_alloc(kHugePageBytes, rounded);
    if (p == nullptr) throw std::bad_alloc();
    madvise(p, rounded, MADV_HUGEPAGE);  // advisory: failure only costs speed
    return static_cast<uchar*>(p);
  }
};

}  // namespace

cv::MatAllocator* LargeImageAllocator() {
  static HugePageMatAllocator* allocator = new HugePageMatAllocator();  // never destroyed
  return allocator;
}

cv::Mat AllocateImage(int rows, int cols, int type) {
  cv::Mat m;
  m.allocator = LargeImageAllocator();
  m.create(rows, cols, type);
  return m;
}

cv::Mat AllocateZeroImage(int rows, int cols, int type) {
  cv::Mat m = AllocateImage(rows, cols, type);
  m.setTo(cv::Scalar::all(0));
  return m;
}

}  // namespace fringe
