#pragma once
// The eval tools' --learned-model: reads an ONNX file and makes it the model of the forecasters
// "learned" and "learned-net" (model/ reads no files; forecast::registerLearnedModel takes the
// bytes and checks that they load and run).

#include <fstream>
#include <sstream>
#include <string>

#include "occ4d/forecast/learned.hpp"

namespace occ4d::tools {

/// A model file's bytes, or why it cannot be read.
inline StatusOr<std::string> readModelFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::error("cannot be read (missing file or no permission)");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

inline Status installLearnedModelFile(const std::string& path) {
  StatusOr<std::string> bytes = readModelFile(path);
  if (!bytes.ok()) return bytes.status();
  return forecast::registerLearnedModel(*bytes);
}

}  // namespace occ4d::tools
