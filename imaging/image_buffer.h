// Buffers for full-frame images. On this machine the first touch of a fresh 72 MB buffer costs
// ~0.27 s in 4 KiB page faults (docs/performance.md in shared/ measures 0.1 s per 36 MB); backed
// by transparent huge pages the same buffer costs ~0.01 s. Every full-frame cv::Mat Fringe
// allocates goes through here.
#ifndef FRINGE_IMAGING_IMAGE_BUFFER_H_
#define FRINGE_IMAGING_IMAGE_BUFFER_H_

#include <opencv2/core.hpp>

namespace fringe {

// A cv::MatAllocator that backs buffers of 4 MiB and more with 2 MiB-aligned memory advised
// for transparent huge pages (madvise MADV_HUGEPAGE; a no-op where THP is off), and smaller
// ones with OpenCV's own allocator. Thread-safe; lives for the whole program.
cv::MatAllocator* LargeImageAllocator();

// A rows x cols image of `type` from LargeImageAllocator (contents uninitialised).
cv::Mat AllocateImage(int rows, int cols, int type);
// The same, zero-filled.
cv::Mat AllocateZeroImage(int rows, int cols, int type);

}  // namespace fringe

#endif  // FRINGE_IMAGING_IMAGE_BUFFER_H_
