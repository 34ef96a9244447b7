// A trained segmentor for the evaluation tests: a tiny MinkUNet probe trained 2 steps on
// mixture_dataset() and loaded back through load_segmentor. Not for: stage behaviour tests.
#pragma once

#include "stages/eval/segmentor.h"

namespace limoe::test {

// Trained and loaded once per process (the work folder is scratch "eval_runner_probe").
const stages::LoadedSegmentor& tiny_probe_on_mixture();

}  // namespace limoe::test
