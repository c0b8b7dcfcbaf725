#pragma once
// The engine version recorded in every result and every cache key (set in CMakeLists.txt).
namespace regocal {
inline constexpr const char* kEngineVersion = REGOCAL_ENGINE_VERSION;
}
