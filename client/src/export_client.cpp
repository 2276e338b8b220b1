#include <atomic>
#include <cstdio>
#include <thread>

#include "dds_util.hpp"
#include "occ4d/client/export.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_export.h"

namespace occ4d::client {

namespace {

struct ExportReplyData {
  int32_t status = 0;
  std::string error;
  std::vector<std::string> written;
  std::vector<StreamedLayer> layers;
  RenderedImage image;
};

}  // namespace

struct ExportClient::Impl {
  Options options;
  std::chrono::milliseconds call_timeout;
  std::string id;
  uint64_t session = transport::randomU64();  ///< this object's reply partition: no other process shares it
  detail::Domain domain;
  detail::Channel exporter, renderer;
  dds_entity_t guard = 0;
  detail::ReplyBook<ExportReplyData> book{id, session};
  std::thread receiver;
  std::atomic<bool> running{true};

  Impl(Options o, std::chrono::milliseconds call)
      : options(detail::checkedOptions(std::move(o))),
        call_timeout((detail::checkTimeout("ExportClient call_timeout", call), call)),
        id(detail::checkedClientId(options)),
        domain(options, id, session) {
    domain.request_lifespan = call_timeout;  // an export waits call_timeout for its answer
    exporter = domain.channel(&occ4d_msgs_ExportRequest_desc, transport::kExportRequestTopic,
                              &occ4d_msgs_ExportReply_desc, transport::kExportReplyTopic);
    renderer = domain.channel(&occ4d_msgs_RenderRequest_desc, transport::kRenderRequestTopic,
                              &occ4d_msgs_RenderReply_desc, transport::kRenderReplyTopic);
    guard = dds_create_guardcondition(domain.participant);
    detail::requireServer({&exporter, &renderer}, options, "occ4d-server with export support");
    book.setServerWait(options.timeout, options.domain_id);
    receiver = std::thread([this] { receive(); });
  }

  ~Impl() {
    running = false;
    dds_set_guardcondition(guard, true);
    if (receiver.joinable()) receiver.join();
  }

  void receive() {
    const dds_entity_t ws = dds_create_waitset(domain.participant);
    dds_waitset_attach(ws, exporter.read_condition, 0);
    dds_waitset_attach(ws, renderer.read_condition, 1);
    dds_waitset_attach(ws, guard, 2);
    // Each reply reader wakes the loop when a writer matches, too (see Domain::channel).
    for (const detail::Channel* c : {&exporter, &renderer}) dds_waitset_attach(ws, c->reply_reader, 3);
    while (running) {
      dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(500));
      if (!running) break;
      book.takeAll<occ4d_msgs_ExportReply>(exporter, [](const occ4d_msgs_ExportReply& m, ExportReplyData* r) {
        for (uint32_t i = 0; i < m.written._length; ++i)
          r->written.emplace_back(m.written._buffer[i] ? m.written._buffer[i] : "");
        for (uint32_t i = 0; i < m.layers._length; ++i) {
          const auto& l = m.layers._buffer[i];
          StreamedLayer s;
          s.key = l.key;
          s.t = l.t;
          s.format = l.format ? l.format : "";
          s.bytes.assign(l.data._buffer, l.data._buffer + l.data._length);
          r->layers.push_back(std::move(s));
        }
      });
      book.takeAll<occ4d_msgs_RenderReply>(renderer, [](const occ4d_msgs_RenderReply& m, ExportReplyData* r) {
        r->image.bytes.assign(m.data._buffer, m.data._buffer + m.data._length);
        r->image.mime = m.mime ? m.mime : "";
      });
    }
    dds_delete(ws);
  }

  template <typename Msg>
  uint64_t send(const detail::Channel& c, Msg& msg) {
    return book.send(c, msg);
  }
  ExportReplyData wait(uint64_t seq, const char* what) { return book.wait(seq, what, call_timeout); }

  ExportReplyData exportCall(const ExportOptions& o, bool stream) {
    occ4d_msgs_ExportRequest req{};
    std::vector<int64_t> keys = o.keys;
    req.layer_keys._buffer = keys.data();
    req.layer_keys._length = req.layer_keys._maximum = uint32_t(keys.size());
    req.relative_keys = o.relative;
    req.ego_frame = o.ego_frame;
    std::vector<char*> formats;
    for (const auto& f : o.formats) formats.push_back(const_cast<char*>(f.c_str()));
    req.formats._buffer = formats.data();
    req.formats._length = req.formats._maximum = uint32_t(formats.size());
    req.name_prefix = const_cast<char*>(o.prefix.c_str());
    req.stream = stream;
    return wait(send(exporter, req), "export");
  }
};

std::string streamedFileName(const std::string& prefix, const StreamedLayer& l, bool with_format) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "layer_%+lld_t%.3fs", static_cast<long long>(l.key), l.t);
  // The format names start with their file's extension: pcd_binary -> pcd, ply_ascii -> ply, bt, ot.
  const std::string extension = l.format.substr(0, l.format.find('_'));
  return prefix + buf + (with_format ? "_" + l.format : "") + "." + extension;
}

ExportClient::ExportClient(Options options, std::chrono::milliseconds call_timeout)
    : impl_(std::make_unique<Impl>(std::move(options), call_timeout)) {}
ExportClient::~ExportClient() = default;

std::vector<std::string> ExportClient::exportLayers(const ExportOptions& options) {
  return impl_->exportCall(options, false).written;
}

std::vector<StreamedLayer> ExportClient::streamLayers(const ExportOptions& options) {
  return impl_->exportCall(options, true).layers;
}

RenderedImage ExportClient::renderImage(const RenderOptions& o) {
  occ4d_msgs_RenderRequest req{};
  std::vector<int64_t> keys = o.keys;
  req.layer_keys._buffer = keys.data();
  req.layer_keys._length = req.layer_keys._maximum = uint32_t(keys.size());
  req.relative_keys = o.relative;
  req.mode = const_cast<char*>(o.mode.c_str());
  req.range_m = o.range_m;
  req.px_per_m = o.px_per_m;
  return impl_->wait(impl_->send(impl_->renderer, req), "render").image;
}

std::vector<uint8_t> ExportClient::render(const RenderOptions& options) { return renderImage(options).bytes; }

}  // namespace occ4d::client
