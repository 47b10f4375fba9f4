// placeholder until the Adam benchmark lands
#include <benchmark/benchmark.h>
