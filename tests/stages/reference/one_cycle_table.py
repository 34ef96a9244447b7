"""Reference learning rates and beta1 of torch.optim.lr_scheduler.OneCycleLR for
tests/stages/test_one_cycle.cc, printed as C++ initialisers. Run once with Debian's torch 1.13:
    /usr/bin/python3 tests/stages/reference/one_cycle_table.py
Each case: (total_steps, pct_start, anneal, div_factor, final_div_factor, max_lr) -> the lr and
beta1 (cycle_momentum, base 0.85, max 0.95) used at each step 0 .. total_steps - 1.
"""
import torch

CASES = [
    (10, 0.2, "cos", 25.0, 100.0, 0.01),
    (7, 0.3, "linear", 10.0, 4.0, 1.0),
    (23, 0.25, "cos", 25.0, 100.0, 0.002),
    (2, 0.2, "cos", 25.0, 100.0, 0.01),
    (1, 0.2, "cos", 25.0, 100.0, 0.01),
]

for total, pct, anneal, div, final_div, max_lr in CASES:
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.AdamW([p], lr=max_lr)
    s = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=max_lr, total_steps=total, pct_start=pct, anneal_strategy=anneal,
        div_factor=div, final_div_factor=final_div, cycle_momentum=True,
        base_momentum=0.85, max_momentum=0.95)
    lrs, betas = [], []
    for step in range(total):
        lrs.append(opt.param_groups[0]["lr"])
        betas.append(opt.param_groups[0]["betas"][0])
        opt.step()
        if step + 1 < total:
            s.step()
    fmt = lambda v: ", ".join("%.17g" % x for x in v)
    print('  {%d, %g, "%s", %g, %g, %g, {%s}, {%s}},' % (total, pct, anneal, div, final_div, max_lr,
                                                    fmt(lrs), fmt(betas)))
