// The export endpoint, on the planning pool. The DDS side only: each request is decoded
// (request_validation.hpp), answered by ExportService (export_service.hpp: layers written under
// config().export_dir as PCD / PLY / .bt / .ot, or PCD bytes streamed back; no DDS) and its
// answer converted into the reply (addServiceEndpoint, endpoints.hpp).

#include <memory>

#include "endpoints.hpp"
#include "export_service.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

namespace occ4d::server {

void registerExportEndpoint(Occ4dServer& server) {
  auto service = std::make_shared<const ExportService>(server.map(), server.config());
  addServiceEndpoint(
      server,
      {transport::kExportRequestTopic, &occ4d_msgs_ExportRequest_desc, transport::kExportReplyTopic,
       &occ4d_msgs_ExportReply_desc, nullptr, /*heavy=*/true},
      decodeExport, [service](const ExportQuery& q) { return service->exportLayers(q); },
      [](const ExportQuery&, std::string why) { return refusedAnswer<ExportOutcome>(std::move(why)); },
      [](ExportOutcome& a, const RequestMeta& meta, const auto& send) {
        std::vector<char*> written_ptrs;
        for (auto& w : a.written) written_ptrs.push_back(w.data());
        std::vector<occ4d_msgs_StreamedLayer> layers_msg;
        size_t stream_bytes = 0;
        for (auto& s : a.streamed) {
          stream_bytes += s.bytes.size();
          occ4d_msgs_StreamedLayer m{};
          m.key = s.key;
          m.t = s.t;
          m.format = s.format.data();
          m.data._buffer = reinterpret_cast<uint8_t*>(s.bytes.data());
          m.data._length = m.data._maximum = uint32_t(s.bytes.size());
          m.data._release = false;
          layers_msg.push_back(m);
        }
        occ4d_msgs_ExportReply reply{};
        reply.header = replyHeader(meta, a.status, a.error);
        setSeq(reply.written, written_ptrs);
        setSeq(reply.layers, layers_msg);
        send(&reply, stream_bytes);
      },
      "export");
}

}  // namespace occ4d::server
