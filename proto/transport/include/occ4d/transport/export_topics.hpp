#pragma once
// Topic names of the export and render requests (proto/occ4d_export.idl).

namespace occ4d::transport {

inline constexpr const char* kExportRequestTopic = "occ4d_export_request";
inline constexpr const char* kExportReplyTopic = "occ4d_export_reply";
inline constexpr const char* kRenderRequestTopic = "occ4d_render_request";
inline constexpr const char* kRenderReplyTopic = "occ4d_render_reply";

}  // namespace occ4d::transport
