#include "simulator/batch_runner/robot_brain.h"

#include "simulator/batch_runner/delta_mapper_brain.h"
#include "simulator/batch_runner/wander_brain.h"

namespace deltamap::sim {

BrainFactory::BrainFactory() {
  // Built-in brains: the starting policy on odometry, and the paper's Δ-mapping pipeline.
  add("wander", &WanderBrain::create);
  add("delta_mapper", &DeltaMapperBrain::create);
}

BrainFactory& BrainFactory::instance() {
  static BrainFactory factory;
  return factory;
}

void BrainFactory::add(const std::string& name, BrainCreator creator) {
  creators_[name] = std::move(creator);
}

core::Result<std::unique_ptr<RobotBrain>> BrainFactory::create(const std::string& name,
                                                               const BrainContext& context) const {
  auto it = creators_.find(name);
  if (it == creators_.end()) {
    std::string known;
    for (const auto& kv : creators_) known += (known.empty() ? "" : ", ") + kv.first;
    return core::Status(core::StatusCode::kNotFound,
                        "unknown brain '" + name + "' (known: " + known + ")");
  }
  return it->second(context);
}

std::vector<std::string> BrainFactory::names() const {
  std::vector<std::string> out;
  for (const auto& kv : creators_) out.push_back(kv.first);
  return out;
}

}  // namespace deltamap::sim
