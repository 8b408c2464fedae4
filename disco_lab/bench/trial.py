"""`disco bench trial`: wall time per free-floating Franka Hand grasp trial (sim_bridge.trial)."""


def run(args) -> int:
    import time

    import numpy as np

    from sim_bridge.objects import make_object
    from sim_bridge.trial import GraspTrialRunner, top_grasp

    rng = np.random.default_rng(args.seed)
    print(f"{'family':8s} {'trials':>6s} {'ms/trial med':>12s} {'p90':>7s} {'cpu ms':>7s} {'compile ms':>10s} "
          f"{'success':>7s} {'warnings':>8s}")
    all_t, all_c = [], []
    for fam in args.families.split(","):
        times, cpu, succ, warn, comp = [], [], 0, 0, []
        for k in range(args.objects):
            obj = make_object(fam, np.random.default_rng(args.seed * 1000 + k))
            t0 = time.perf_counter()
            runner = GraspTrialRunner(obj)
            comp.append(time.perf_counter() - t0)
            T, w = top_grasp(obj)
            for i in range(args.trials):
                Ti = T.copy()
                Ti[:3, 3] += rng.normal(0, 0.01, 3)  # perturbed around the scripted grasp
                t0, c0 = time.perf_counter(), time.process_time()
                r = runner.run(Ti, w, seed=i)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                succ += r.success
                warn += bool(r.warnings)
        all_t += times
        all_c += cpu
        print(f"{fam:8s} {len(times):6d} {1e3 * np.median(times):12.1f} {1e3 * np.percentile(times, 90):7.1f} "
              f"{1e3 * np.median(cpu):7.1f} "
              f"{1e3 * np.median(comp):10.1f} {succ / len(times):7.2f} {warn:8d}")
    print(f"all      {len(all_t):6d} {1e3 * np.median(all_t):12.1f} ms/trial median "
          f"({1.0 / np.median(all_t):.0f} trials/s wall; {1e3 * np.median(all_c):.1f} ms CPU/trial; "
          f"wall > CPU means the cores are shared)")
    return 0
