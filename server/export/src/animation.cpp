// Motion-JPEG .avi: OpenCV's built-in AVI writer, so it works without ffmpeg or GStreamer.

#include <opencv2/videoio.hpp>

#include "occ4d/render/render.hpp"

namespace occ4d::render {

Status writeAvi(const std::vector<cv::Mat>& frames, const std::string& path, double fps) {
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  if (frames.empty()) return fail("no frames");
  if (!(fps > 0 && fps <= 120)) return fail("fps must be in (0, 120]");
  const cv::Size size = frames[0].size();
  for (size_t i = 0; i < frames.size(); ++i)
    if (frames[i].size() != size || frames[i].type() != CV_8UC3)
      return fail("frame " + std::to_string(i) + " is not a BGR image the size of frame 0");
  cv::VideoWriter writer;
  // CAP_OPENCV_MJPEG: the encoder compiled into OpenCV itself, present in every build.
  if (!writer.open(path, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, size, true))
    return fail("OpenCV could not open '" + path + "' for MJPG video");
  for (const cv::Mat& f : frames) writer.write(f);
  writer.release();
  return Status::success();
}

}  // namespace occ4d::render
