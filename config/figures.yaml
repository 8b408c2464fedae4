# Every evaluation figure of the README ("Measured figures", the table between the markers
# <!-- figures:begin --> and <!-- figures:end -->), one entry each (disco_lab.figures):
#   id        short name (disco figures --only ID)
#   what      the README row's first column
#   command   the exact command that writes `json` (a run's JSON records it: the two must be equal)
#   json      the JSON it writes; the row's figure is rendered from it, never typed
#   render    how: paper_table (methods: which rows of the grasp table), sampler_noise, steps,
#             awaiting (no number: the recorded command does not regenerate the JSON; `reason` says why)
#   quick     flag -> value overrides of `command` for `disco figures --quick` (CI size); output
#             flags (--out-json, --out-md, --png, --fig-dir, --json, --out) go to a temp dir there
# `disco figures` runs every command that is not awaiting and rewrites the README table from the JSONs.
figures:
  - id: grasp_table_test_strict
    what: "the paper's grasp-pose table on the TEST split (20 new objects, 5 per family; 16 tasks, free space, raw samples, gamma 1 as chosen on validation), our strict protocol (approach, gravity, lift and shake); ± standard error clustered by instance, the paper's number in brackets"
    command: "disco eval paper --tasks config/eval/paper_tasks.yaml --data data/grasps_free --split test --model models/grasp_diffusion_free --langdiff models/grasp_langdiff --goaldiff models/grasp_goaldiff --methods none,langdiff,goaldiff,vanilla,disco,disco_gt --trials 100 --instances 0 --env free --protocol strict --gamma 1.0 --keyframe-noise-cm 0.0 --screen none --oversample 4 --seed 0 --threads 1 --out-json models/grasp_diffusion_free/eval_paper_test_strict.json --out-md docs/figures/eval_paper_test_strict.md --png docs/figures/eval_paper_test_strict.png"
    json: models/grasp_diffusion_free/eval_paper_test_strict.json
    render: paper_table
    methods: [disco, vanilla, goaldiff, langdiff, none]
    quick: {--trials: 1, --instances: 1, --only: mug_rim, --methods: none}
  - id: grasp_table_test_se3dif
    what: "the same table under the paper's protocol (se3dif: SE(3)-DiffusionFields' evaluator, gravity off, the hand placed at the grasp, close, pull up, object within 0.3 m)"
    command: "disco eval paper --tasks config/eval/paper_tasks.yaml --data data/grasps_free --split test --model models/grasp_diffusion_free --langdiff models/grasp_langdiff --goaldiff models/grasp_goaldiff --methods none,langdiff,goaldiff,vanilla,disco,disco_gt --trials 50 --instances 0 --env free --protocol se3dif --gamma 1.0 --keyframe-noise-cm 0.0 --screen none --oversample 4 --seed 0 --threads 1 --out-json models/grasp_diffusion_free/eval_paper_test_se3dif.json --out-md docs/figures/eval_paper_test_se3dif.md --png docs/figures/eval_paper_test_se3dif.png"
    json: models/grasp_diffusion_free/eval_paper_test_se3dif.json
    render: paper_table
    methods: [disco, vanilla, goaldiff, langdiff, none]
    quick: {--trials: 1, --instances: 1, --only: mug_rim, --methods: none}
  - id: grasp_table_test_screened
    what: "DISCO + screening (not the paper's protocol: 4x samples, the ones whose open hand clears the observed cloud kept in denoising-score order), test split, strict protocol"
    command: "disco eval paper --tasks config/eval/paper_tasks.yaml --data data/grasps_free --split test --model models/grasp_diffusion_free --langdiff models/grasp_langdiff --goaldiff models/grasp_goaldiff --methods disco --trials 50 --instances 0 --env free --protocol strict --gamma 1.0 --keyframe-noise-cm 0.0 --screen hand --oversample 4 --seed 0 --threads 1 --out-json models/grasp_diffusion_free/eval_paper_test_screened.json --out-md docs/figures/eval_paper_test_screened.md --png docs/figures/eval_paper_test_screened.png"
    json: models/grasp_diffusion_free/eval_paper_test_screened.json
    render: paper_table
    methods: [disco]
    quick: {--trials: 1, --instances: 1, --only: mug_rim, --oversample: 2}
  - id: grasp_noise2_test
    what: "the grasp table's keyframe methods with 2 cm Gaussian noise on every position keyframe (a VLM's imprecision), test split, raw samples, strict protocol"
    command: "disco eval paper --tasks config/eval/paper_tasks.yaml --data data/grasps_free --split test --model models/grasp_diffusion_free --langdiff models/grasp_langdiff --goaldiff models/grasp_goaldiff --methods goaldiff,vanilla,disco --trials 30 --instances 0 --env free --protocol strict --gamma 1.0 --keyframe-noise-cm 2.0 --screen none --oversample 4 --seed 0 --threads 1 --out-json models/grasp_diffusion_free/eval_paper_test_noise2.json --out-md docs/figures/eval_paper_test_noise2.md --png docs/figures/eval_paper_test_noise2.png"
    json: models/grasp_diffusion_free/eval_paper_test_noise2.json
    render: paper_table
    methods: [disco, vanilla, goaldiff]
    quick: {--trials: 1, --instances: 1, --only: mug_rim, --methods: disco}
  - id: free_noise_curve_validation
    what: "keyframe noise 0 / 2 / 5 cm, free space, validation split: lifted by the keyframe's part; the gamma sweep that chose DISCO's gamma (on validation)"
    command: "disco eval sampler --model models/grasp_diffusion_free --data data/grasps_free --instances 0 --uncond-samples 32 --samples 6 --noise-cm 0,2,5 --modes none,vanilla,disco --gammas 1e-3,1e-2,1e-1,1,10 --sweep-noise-cm 2.0 --top-k 0 --env free --seed 0 --threads 1 --out-json models/grasp_diffusion_free/eval_metrics.json --fig-dir docs/figures/free"
    json: models/grasp_diffusion_free/eval_metrics.json
    render: sampler_noise
    quick: {--instances: 1, --uncond-samples: 2, --samples: 1, --noise-cm: "0", --modes: none, --gammas: "1"}
  - id: steps_validation
    what: "success against reverse steps x samples (tabletop model, validation split): unconditional success at 32 samples per request"
    command: "disco eval steps --model models/grasp_diffusion --data data/grasps --instances 0 --steps 10,20,30,50 --samples 16,32,64,128 --trials 8 --seed 0 --threads 1 --out-json docs/figures/eval_steps.json --png docs/figures/eval_steps.png"
    json: docs/figures/eval_steps.json
    render: steps
    quick: {--instances: 1, --steps: "10", --samples: "16", --trials: 1}
  - id: cell_table
    what: "the paper's real-robot table in the simulated cell (the whole cell, execute on)"
    command: "disco eval cell --tasks config/eval/paper_tasks.yaml --trials 20 --methods goaldiff,vanilla,disco --scenes single,cluttered --splits seen,unseen --goal-model models/grasp_goaldiff --lift-min 0.05 --seed 0 --out /tmp/disco_eval_cell --out-json models/grasp_diffusion/eval_cell.json --out-md docs/figures/eval_cell.md --png docs/figures/eval_cell.png"
    json: models/grasp_diffusion/eval_cell.json
    render: awaiting
    reason: "its JSON merges two 10-goal runs (--seed 0 and --seed 1), which this command did not produce, and the table is not yet symmetric (GoalDiff uses the free-space checkpoint; only DISCO gets the table's QP rows and the weaker-pull retry); to be re-run on the test split once it is"
    quick: {--trials: 1, --scenes: single, --splits: seen, --methods: disco}
  - id: approach_validation
    what: "approach keyframe \"from the top\" / \"from the side\": grasps within 30 degrees, lift success"
    command: "disco eval approach --model models/grasp_diffusion --data data/grasps --out-json models/grasp_diffusion/eval_approach.json"
    json: models/grasp_diffusion/eval_approach.json
    render: awaiting
    reason: "its JSON records a run of models/grasp_diffusion_v3 written to /tmp with --gamma-approach 1,10, not this command"
    quick: {--instances: 1, --samples: 1, --sweep-gammas: "1", --sweep-samples: 2}
  - id: uncond_zy_validation
    what: "unconditional physics success, 20 validation instances, the committed [z, y] tabletop model"
    command: "disco eval sampler --model models/grasp_diffusion --data data/grasps --uncond-samples 32 --samples 1 --noise-cm 0 --modes none --skip-sweep --out-json models/grasp_diffusion/eval_uncond.json --fig-dir docs/figures"
    json: models/grasp_diffusion/eval_uncond.json
    render: awaiting
    reason: "no JSON of this run was committed (the README's 85.9 % was typed from its print-out)"
    quick: {--instances: 1, --uncond-samples: 2, --skip-cond: true}
  - id: xy_keyframes_validation
    what: "lifted by the keyframe's part and the gamma sweep, the earlier [x, y] tabletop model (validation split)"
    command: "disco eval sampler --model models/grasp_diffusion_xy --data data/grasps --instances 0 --uncond-samples 32 --samples 8 --noise-cm 0,2,5 --modes none,vanilla,disco --gammas 1e-5,1e-4,1e-3,1e-2,1e-1,1,10 --sweep-noise-cm 2.0 --top-k 0 --seed 0 --threads 1 --out-json models/grasp_diffusion_xy/eval_metrics.json --fig-dir docs/figures"
    json: models/grasp_diffusion_xy/eval_metrics.json
    render: awaiting
    reason: "its JSON records --model models/grasp_diffusion --out-json models/grasp_diffusion/eval_metrics.json (before the model was moved to models/grasp_diffusion_xy), so the recorded command now evaluates the [z, y] model"
    quick: {--instances: 1, --uncond-samples: 2, --samples: 1, --noise-cm: "0", --modes: disco, --gammas: "1"}
  - id: reasoner_parts_validation
    what: "offline reasoner: keyframe within 3 cm of the intended part"
    command: "disco eval reasoner --json models/reasoner/eval_reasoner.json"
    json: models/reasoner/eval_reasoner.json
    render: awaiting
    reason: "no JSON of the run was committed (the README's figures were typed from print-outs), and the intended parts come from the offline reasoner's own conventions (issue #23: to be cited and measured on new wordings)"
    quick: {--scenes: 1, --families: [mug]}
  - id: reasoner_composed_validation
    what: "offline reasoner, composed references (negation, exclusion, relations, superlatives/ordinals, plurals, unlisted verbs)"
    command: "disco eval reasoner --instructions config/eval/reasoner_composed.yaml --scenes 3 --seed 120000 --json models/reasoner/eval_reasoner_composed.json"
    json: models/reasoner/eval_reasoner_composed.json
    render: awaiting
    reason: "no JSON of the run was committed (the README's figures were typed from print-outs)"
    quick: {--scenes: 1, --families: [mug]}
  - id: segmentation
    what: "segmentation: scenes with one object split in two, 1000 sim scenes"
    command: "disco eval segmentation --scenes 1000 --seed 50000 --json models/perception/eval_segmentation.json"
    json: models/perception/eval_segmentation.json
    render: awaiting
    reason: "no JSON of the run was committed (the README's figures were typed from print-outs)"
    quick: {--scenes: 2}
