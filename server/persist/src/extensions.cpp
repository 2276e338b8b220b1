#include "occ4d/persist/extensions.hpp"

#include <optional>

#include "occ4d/persist/failover.hpp"
#include "occ4d/persist/persistence.hpp"

namespace occ4d::persist {
namespace {

class PersistencePart : public server::ServerExtension {
 public:
  explicit PersistencePart(server::Occ4dServer& server) : server_(server) {}
  void prepare() override { persistence_.emplace(server_); }  // restores into the map
  Status start() override {
    persistence_->start();
    return Status::success();
  }
  void finish() override { persistence_->stop(); }  // ingest has stopped: the last snapshot is complete

 private:
  server::Occ4dServer& server_;
  std::optional<Persistence> persistence_;
};

class FailoverPart : public server::ServerExtension {
 public:
  explicit FailoverPart(server::Occ4dServer& server) : member_(server) {}
  Status start() override { return member_.start(); }
  void stop() override { member_.stop(); }

 private:
  FailoverMember member_;
};

}  // namespace

StatusOr<std::unique_ptr<server::ServerExtension>> makePersistenceExtension(server::Occ4dServer& server) {
  if (server.config().persist_path.empty()) return std::unique_ptr<server::ServerExtension>();
  return std::unique_ptr<server::ServerExtension>(std::make_unique<PersistencePart>(server));
}

StatusOr<std::unique_ptr<server::ServerExtension>> makeFailoverExtension(server::Occ4dServer& server) {
  if (server.config().failover_id.empty()) return std::unique_ptr<server::ServerExtension>();
  return std::unique_ptr<server::ServerExtension>(std::make_unique<FailoverPart>(server));
}

}  // namespace occ4d::persist
