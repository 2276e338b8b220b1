#pragma once
// PandaSet's devkit layout (lidar/NN.pkl.gz, lidar/poses.json, annotations/cuboids|semseg/) read
// through tools/import/pandaset_to_occ4d.py, which converts a scene into occ4d's import format
// (docs/IMPORT.md, "PandaSet"). The pickles need Python with pandas; the C++ side finds the
// interpreter (configured: /usr/bin/python3) and the script, runs it into a temporary directory
// and hands that to readInput.

#include <string>

#include "occ4d/model/status.hpp"

namespace occ4d::import {

enum class InputFormat { kOcc4d, kPandaSet };

/// occ4d's format when `root` holds sequence.json; PandaSet when it holds lidar/ and
/// annotations/; otherwise why neither.
StatusOr<InputFormat> detectFormat(const std::string& root);

/// A temporary directory (mkdtemp), removed with everything in it when this goes.
class TempDir {
 public:
  /// Empty path() when it cannot be made.
  explicit TempDir(const std::string& prefix);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

struct PandaSetOptions {
  int sensor = 0;      ///< d == 0: the 360 deg Pandar64; 1: the forward PandarGT
  bool quiet = false;  ///< no summary line from the converter
  std::string python;  ///< interpreter; empty: the configured one (OCC4D_PYTHON3)
  std::string script;  ///< converter; empty: pandasetConverter()
};

/// The converter script: $OCC4D_PANDASET_CONVERTER, else next to the installed tool
/// (../share/occ4d/), else the source tree's.
std::string pandasetConverter();

/// Runs the converter on `root`, writing occ4d's import format into `out_dir` (which must
/// exist). On a fault, the converter's message (naming the file) or why it could not run.
Status convertPandaSet(const std::string& root, const std::string& out_dir, const PandaSetOptions& opt);

}  // namespace occ4d::import
