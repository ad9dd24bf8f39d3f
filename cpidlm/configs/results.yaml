# What scripts/make_results.py puts into RESULTS.md. Each section names the evaluation
# folder(s) written by evaluate.py; the script reads their CSV tables, provenance.json and
# runs.csv, and each run's train_summary.json. Nothing here is a number: every figure in
# RESULTS.md comes from those files.
title: "cpidlm results on the shared real data"
intro: >-
  Every table below was produced under the protocol of docs/protocol.md (leakage-free group split of
  NGSIM I-80 platoons 60/20/20 by shared vehicles, seed 0; P = 50, dt = 0.1 s; test
  windows every 5 steps; RMSE pooled over steps 1..h and all predicted followers) on
  this 2-core CPU with one torch thread. Tables 1-3, the predicted-leader and the
  generalization tables are made from `python train.py -m experiment=tables`: every
  trainable model with the settings its search chose on the validation platoons
  (`cpidlm/configs/tuned/<model>.yaml`, section "Every trainable model tuned with the same
  budget"), three seeds each, under the budget of `cpidlm/configs/experiment/paper.yaml` (up to
  20 epochs of 18.2k windows, batch 256, the horizon-balanced objective of
  `cpidlm/configs/train/default.yaml`, early stopping on its validation score with patience 3).
  Every model predicts through the driver response lag of the shared rollout; the
  training time and the setup time (SAM, IDM calibration) of every run are listed with
  the tables. Mean +- sample standard deviation over training seeds; the "runs" column of
  each time table says how many seeds a row has. Sections without committed results
  (their copies under `results/runs/`) say "not run yet" with their command. The two
  reference rows need no training. The sections after the tuning table record earlier
  configurations and the choices made on validation.
# the first screen of RESULTS.md: one line each on data, split and protocol (the revisions
# are generated from the headline's evaluation folders), then the headline table
summary_lines:
  - "Data: NGSIM I-80 platoons of six vehicles (the peer re-extraction), 0.1 s; zero-shot sets: the NGSIM I-80 pairs of 5:00-5:30 pm, OpenACC AstaZero and the Coifman-Li re-extraction; generalization: OpenACC's human-driven runs (docs/datasets.md)."
  - "Splits: the group split (60/20/20 of the platoons by shared vehicles, seed 0) and the peer split (`cpidlm/splits/ngsim-i80-platoons-peer.json`: 23 training, 15 test platoons); choices on validation platoons only."
  - "Protocol (docs/protocol.md): 50 steps (5 s) of history, follower speed and gap RMSE pooled over steps 1..h and every predicted follower; `platoon` setting: every follower of the window predicted, the front vehicle's recorded future given."
headline:
  about: >-
    Follower speed RMSE (m/s; mean ± sample std over the training seeds) pooled over
    steps 1..h in the `platoon` setting, on each
    test split and data set: CPIDLM, the trained model with the lowest mean at each
    horizon (named in its cell; branch-alone and seed-ensemble rows do not count), the
    calibrated IDM, constant speed and constant acceleration. The peer split and the
    zero-shot sets are the one default CPIDLM and every model trained as it is
    (`multirun/peer30`, section "The peer comparison with the one default CPIDLM"); the
    group split and OpenACC rows are the tuned settings of the paper's tables, an earlier
    CPIDLM configuration ("Table 2 analogue", "Generalization"), not yet retrained with
    the current defaults.
  metric: speed_rmse
  columns: [h=1, h=10, h=50]
  digits: 4
  model: cpidlm
  references: [idm, constant_speed, constant_acceleration]
  sets:
    - label: NGSIM I-80 group split, test (tuned settings)
      eval_dir: multirun/tables/eval/platoon-test
    - label: NGSIM I-80 peer split, test
      eval_dir: multirun/peer30/eval/platoon-test
    - label: "zero-shot: NGSIM I-80 pairs, 5:00-5:30 pm"
      eval_dir: multirun/peer30/eval/zeroshot-ngsim-pairs-late
    - label: "zero-shot: OpenACC AstaZero"
      eval_dir: multirun/peer30/eval/zeroshot-openacc-astazero
    - label: "zero-shot: Coifman-Li NGSIM I-80"
      eval_dir: multirun/peer30/eval/zeroshot-coifman-li
    - label: "OpenACC human-driven, test period, zero-shot (tuned settings)"
      eval_dir: multirun/generalization/eval/f0.0
    - label: "OpenACC human-driven, test period, fine-tuned on 100 % (tuned settings)"
      eval_dir: multirun/generalization/eval/f1.0
  claim:
    eval_dir: multirun/peer30/eval/pair-predicted-leader-test
    metric: speed_rmse
    digits: 4
    text: >-
      Against the CPIDLM paper's public code on the peer split (the `pair` setting with
      a learned leader model, every window of the 15 test platoons; speed RMSE pooled
      over steps 1..K, its figures from docs/protocol.md), the default
    reference: {h=10: 0.072, h=20: 0.221}
  notes:
    - "Test reads: the `multirun/peer30` runs read the peer split's test platoons and each zero-shot set twice, once per configuration (without, then with the collision guard and the default smoother; the tables here are the second); the group split's test platoons were read once per configuration of the sections listed as superseded and once by the tuned tables; OpenACC's test period once by the generalization runs. Validation choices read validation platoons only."
# row order: CPIDLM, the paper's baselines, its ablations, then the reference rows
model_order: [cpidlm, "cpidlm (physics branch)", "cpidlm (data branch)", cpidlm_h,
  "cpidlm_h (ensemble of 3)", "cpidlm_h (physics branch)", "cpidlm_h (data branch)", lstm,
  "lstm (ensemble of 3)", cpidlm_h_sam, "cpidlm_h_sam (physics branch)", cpidlm_h_random,
  "cpidlm_h_random (physics branch)", cpidlm_h_permuted, "cpidlm_h_permuted (physics branch)",
  cpidlm_h_full, "cpidlm_h_full (physics branch)", cpidlm_h_empty,
  "cpidlm_h_empty (physics branch)", lnn, transformer, idm, pl_idm, pt_idm, pn_idm, pil_idm, pit_idm,
  cpl_idm, cpt_idm, cpl_idm_r, cpl_idm_p, cpidlm_t, "cpidlm_t (physics branch)",
  "cpidlm_t (data branch)", cpidlm_l, "cpidlm_l (physics branch)", "cpidlm_l (data branch)",
  cpidlm_a, "cpidlm_a (physics branch)", "cpidlm_a (data branch)", cpidlm_i, constant_speed,
  constant_acceleration]
train_commands:
  - python train.py -m experiment=tables    # the 16 tuned trainable models x seeds 0, 1, 2 into multirun/tables/<model>_seed<seed>
  - python train.py experiment=paper model=idm hydra.run.dir=multirun/tables/idm_seed0    # the calibrated IDM (nothing to tune or seed)
  - python -m cpidlm.training.leader experiment=paper hydra.run.dir=outputs/leaders/paper    # the learned leader model of the predicted-leader table
  # earlier configurations (the sections after the tuning table)
  # the runs below were trained while the causal model configs pinned SAM's adversarial
  # objective (the model.net.physics.sam overrides restore it; the defaults now use
  # cpidlm/configs/causal/sam.yaml)
  - python train.py -m experiment=table2 model=cpidlm seed=0,1,2 model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1
  - python train.py -m experiment=table2 model=lstm seed=0,1,2
  - python train.py -m experiment=table2 model=cpidlm_i seed=0 model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1
  - python train.py -m experiment=table2    # all 17 models, seed 0 (with the default SAM now): not yet redone for this revision
  - python train.py experiment=peer model=cpidlm_h seed=0 model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=multirun/peer_nonlinear/cpidlm_h_seed0    # and seed=1, seed=2; model=lstm (without the SAM overrides) seeds 0-2 into lstm_seed0..2
  - python train.py experiment=peer model=cpidlm_h seed=0 model.net.data_branch.highway.hidden=128 model.net.data_branch.highway.dropout=0.3 model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=multirun/peer_nl128/cpidlm_h_seed0    # and seed=1; hidden=64 dropout=0.2 into multirun/peer_nl64, hidden=64 dropout=0.1 into multirun/peer_nl64d1, hidden=0 into multirun/peer_f20 (validation only)
  - python train.py experiment=peer model=cpidlm_h seed=0 model.net.data_branch.highway.hidden=0 train.future=50 train.objective.horizons=[1,5,10,20,30,50] model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=multirun/peer_relative/cpidlm_h_seed0    # and seed=1, seed=2: the previous configuration (linear highway, F = 50)
  - python train.py experiment=paper model=cpidlm_h seed=0 model.net.data_branch.highway.hidden=0 model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=multirun/table2_relative/cpidlm_h_seed0    # and seed=1, seed=2
  - python train.py experiment=paper model=cpidlm_h seed=0 model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=multirun/table2_nonlinear/cpidlm_h_seed0    # and seed=1, seed=2 (before the causal configs' SAM pins were dropped)
  - python train.py experiment=peer model=lstm seed=1 train.future=50 train.objective.horizons=[1,5,10,20,30,50] hydra.run.dir=multirun/peer_relative/lstm_seed1    # and seed=2; lstm_seed0 is multirun/peer_highway/lstm_seed0
  - python train.py experiment=peer model=cpidlm_h seed=0 model.net.data_branch.highway.hidden=0 model.net.data_branch.highway.train=false train.future=50 train.objective.horizons=[1,5,10,20,30,50] model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=outputs/runs/peer_cpidlm_h_fixed_seed0    # and seed=1: the highway held at its fit (validation only)
  - python train.py experiment=peer model=cpidlm_h seed=0 model.net.data_branch.highway.hidden=0 model.net.data_branch.highway.inputs=levels train.future=50 train.objective.horizons=[1,5,10,20,30,50] model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.run.dir=multirun/peer_highway/cpidlm_seed0    # the highway's earlier level inputs (run as model=cpidlm with the two overrides of cpidlm_h)
  - python train.py experiment=peer model=lstm seed=0 train.future=50 train.objective.horizons=[1,5,10,20,30,50] hydra.run.dir=multirun/peer_highway/lstm_seed0
  - python train.py -m experiment=peer model=cpidlm seed=0 train.future=50 train.objective.horizons=[1,5,10,20,30,50] model.net.physics.sam.objective=adversarial model.net.physics.sam.orientation=independent model.net.physics.sam.gate_init=0.0 model.net.physics.sam.gate_warmup=0.1 hydra.sweep.dir=multirun/peer    # the previous CPIDLM configuration
  - python -m cpidlm.training.leader experiment=peer hydra.run.dir=outputs/leaders/peer
  # with the default SAM settings
  - python train.py experiment=peer model=cpidlm_h model.name=cpidlm_h_sam model.net.physics.causal=sam seed=0 hydra.run.dir=multirun/peer_graphs/sam_seed0    # and seeds 1, 2, and causal=random, permuted, full, empty (model.name=cpidlm_h_<graph>, folder <graph>_seed<seed>)
  - python train.py experiment=peer model=<model> seed=<0|1|2> hydra.run.dir=multirun/peer_all/<model>_seed<seed>    # cpidlm_h and every model of the tables with its own config (not the tuned settings); model=idm seed=0 only
sections:
  - id: table1
    status: final
    reader_tables: [speed_rmse]   # RESULTS.md; the log has gap RMSE and both MAPEs
    title: "Table 1 analogue: `pair` setting, h = 1 (one step ahead)"
    evaluate: python evaluate.py runs_dir=multirun/tables eval.setting=pair eval.branches=[physics,data]
    eval_dir: multirun/tables/eval/pair-test
    tables: [speed_rmse, gap_rmse, speed_mape, gap_mape]
    columns: [h=1]
    digits: 4
    training_times: true
  - id: table2
    status: final
    title: "Table 2 analogue: `platoon` setting, h = 5 ... 50"
    evaluate: python evaluate.py runs_dir=multirun/tables eval.setting=platoon eval.branches=[physics,data]
    eval_dir: multirun/tables/eval/platoon-test
    tables: [speed_rmse, gap_rmse]
    reader_tables: [speed_rmse]   # RESULTS.md: speed; the gap table is in the log
    columns: [h=5, h=10, h=15, h=20, h=25, h=30, h=50]
    figures: [rmse_vs_horizon.png]
    compare: {model: cpidlm, metric: gap_rmse, columns: [h=20, h=25, h=30, h=50], deterministic: [idm]}
    ablations:
      metric: gap_rmse
      columns: [h=5, h=10, h=20, h=30, h=50]
      pairs:
        - [cpidlm, cpidlm_t, "the liquid network (against a Transformer)"]
        - [cpidlm, cpidlm_l, "the liquid network (against an LSTM)"]
        - [cpidlm, cpidlm_a, "the adaptive gate (against one fixed k)"]
        - [cpidlm, cpl_idm, "the data branch (against CPL-IDM, physics alone)"]
        - [cpl_idm, pl_idm, "the causal graph (against none)"]
        - [cpl_idm, cpl_idm_r, "SAM's graph (against a random one)"]
        - [cpl_idm, cpl_idm_p, "SAM's graph (against a permuted one)"]
  - id: tuning
    status: validation
    title: "Every trainable model tuned with the same budget (validation only)"
    about: >-
      One Optuna search per model (`cpidlm/configs/tune/<model>.yaml`, TPE sampler, seed 0, the
      first 3 trials random): the same number of trials and the same budget per trial for
      all 16 trainable models, on the group split's validation platoons
      (`experiment=paper`). Every model searches the learning rate and its width; the
      fused models also the weights of their branch-alone objectives, PIL/PIT-IDM the
      weight of their physics loss. The score is the best validation score of the trial
      (horizon-balanced, 1 per quantity = constant acceleration, lower is better); the
      speed and gap weights stay fixed because they weigh that score too. The test split is
      not read. Each model's best trial becomes `cpidlm/configs/tuned/<model>.yaml`. Trials ran
      two at a time (two searches side by side) on the 2-core machine.
    command: python train.py -m tune=cpidlm   # and every other trainable model; then python scripts/collect_tuning.py
    include: results/tuning/summary.md
  - id: robust_peer
    status: final
    title: "The peer comparison with the one default CPIDLM: follower speed RMSE (m/s) pooled over steps 1..K on every pair window (stride 1) of the peer split's 15 test platoons"
    about: >-
      `python train.py experiment=peer model=<model> seed=<0|1|2>
      hydra.run.dir=multirun/peer30/<model>_seed<seed>` and the learned leader model
      `python -m cpidlm.training.leader experiment=peer hydra.run.dir=outputs/leaders/peer30`.
      CPIDLM is `model=cpidlm` with its defaults, the configuration of every table that
      follows it in this group: trained on all 50 future steps over the horizon-balanced
      objective (h = 1, 5, 10, 20, 30, 50), not on the 20 steps this comparison reads. Every
      other model is its own config in `cpidlm/configs/model/`, trained the same way; the
      calibrated IDM is deterministic (one run). The CPIDLM paper's public code, measured on
      the same windows with its own learned leader model, gave 0.072 at K = 10 and 0.221 at
      K = 20. Every prediction goes through the rollout's collision guard and reads its
      history through the default smoother of noisy windows (`eval.guard`,
      `eval.inputs.smoother`; both chosen on validation, sections (5) and (6) below; the
      smoother leaves every window of these data sets as recorded). Test reads of this
      group: the runs of `multirun/peer30` read the peer split's test platoons and each
      zero-shot set twice in all, once per configuration: first without the guard and with
      the recorded histories (the tables of the previous revision), then, for the tables
      here, with both, once per table (pair with the true and the learned leader, platoon,
      each noise level raw and smoothed, each zero-shot set, the closed loop). The choices
      of the sections "Robustness choices on validation" read validation platoons only.
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/pair-test
        eval_dir: multirun/peer30/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer30 eval.stride=1 eval.horizons=[1,5,10,20] eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/pair-predicted-leader-test
        eval_dir: multirun/peer30/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=5, h=10, h=20]
    digits: 4
    compare: {model: cpidlm, metric: speed_rmse, columns: [h=5, h=10, h=20], deterministic: [idm]}
    training_times: true
  - id: robust_horizons
    status: final
    title: "Short and long horizons at once: the same runs in the `platoon` setting on the peer split's test platoons, h = 1 ... 50 (every follower, the recorded front vehicle)"
    about: >-
      The same runs as the table above, every window of the test platoons (stride 5). A
      CPIDLM trained on the 20 steps of the earlier peer configuration was best up to h = 20
      and diverged beyond it (speed at h = 50: 0.936 against the LSTM's 0.530); trained on
      all 50 steps it holds at both ends.
    evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.out_dir=multirun/peer30/eval/platoon-test
    eval_dir: multirun/peer30/eval/platoon-test
    tables: [speed_rmse, gap_rmse]
    columns: [h=1, h=5, h=10, h=20, h=30, h=50]
    figures: [rmse_vs_horizon.png]
    compare: {model: cpidlm, metric: speed_rmse, columns: [h=10, h=20, h=30, h=50], deterministic: [idm]}
  - id: robust_noise_raw
    status: final
    reader_tables: [speed_rmse]
    title: "Raw inputs: the same runs when every history gets white position noise (and the differentiated noise on speed and acceleration), `platoon` setting, peer split's test platoons"
    about: >-
      `eval.inputs.position_noise=<std>`: what a model reads of each window's history is the
      recording plus white position noise of that standard deviation, with speed and
      acceleration carrying the noise of differentiated positions (0.1 m is 1.4 m/s and
      24 m/s^2 at dt = 0.1 s), as in a raw recording; errors are measured against the
      recorded future. Noise seed 0: every model reads the same noisy windows. This table
      reads them raw (`eval.inputs.smoother=null`), which is not the default: the next
      table is. Nothing was trained on noise (see "Robustness choices on validation" for
      the augmentation that was tried).
    combine:
      "0 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.out_dir=multirun/peer30/eval/platoon-test
        eval_dir: multirun/peer30/eval/platoon-test
      "0.1 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[10,50] eval.inputs.position_noise=0.1 eval.inputs.smoother=null eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-test-noise0.1-raw
        eval_dir: multirun/peer30/eval/platoon-test-noise0.1-raw
      "0.3 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[10,50] eval.inputs.position_noise=0.3 eval.inputs.smoother=null eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-test-noise0.3-raw
        eval_dir: multirun/peer30/eval/platoon-test-noise0.3-raw
      "0.5 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[10,50] eval.inputs.position_noise=0.5 eval.inputs.smoother=null eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-test-noise0.5-raw
        eval_dir: multirun/peer30/eval/platoon-test-noise0.5-raw
    tables: [speed_rmse, gap_rmse]
    columns: [h=10, h=50]
    compare: {model: cpidlm, metric: speed_rmse, columns: [h=10, h=50], deterministic: [idm]}
  - id: robust_noise_smoothed
    status: final
    reader_tables: [speed_rmse]
    title: "Raw inputs as every evaluation reads them by default: the same noisy histories, each smoothed on its own by the RTS Kalman smoother told its estimated noise"
    about: >-
      `eval.inputs.position_noise=<std>` with the default
      `eval.inputs.smoother={method:kalman,position_noise:auto,jerk_noise:0.3}`: each
      window's white position noise is estimated from the third differences of its history
      positions, and a noisy window is smoothed within the window (causal: nothing after the
      prediction time is read) by the Kalman smoother told that estimate, speed and
      acceleration from the smoothed positions, for every model and the reference rows
      alike. The estimate, the smoother's jerk_noise 0.3 m/s^3 and the rule were chosen on
      the validation platoons (see "Robustness choices on validation", (3) and (6)).
    combine:
      "0.1 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[10,50] eval.inputs.position_noise=0.1 eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-test-noise0.1
        eval_dir: multirun/peer30/eval/platoon-test-noise0.1
      "0.3 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[10,50] eval.inputs.position_noise=0.3 eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-test-noise0.3
        eval_dir: multirun/peer30/eval/platoon-test-noise0.3
      "0.5 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.setting=platoon eval.horizons=[10,50] eval.inputs.position_noise=0.5 eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-test-noise0.5
        eval_dir: multirun/peer30/eval/platoon-test-noise0.5
    tables: [speed_rmse, gap_rmse]
    columns: [h=10, h=50]
    compare: {model: cpidlm, metric: speed_rmse, columns: [h=10, h=50], deterministic: [idm]}
  - id: robust_zeroshot
    status: final
    reader_tables: [speed_rmse]
    title: "Zero-shot: the peer runs, trained on NGSIM I-80 platoons only, evaluated without fine-tuning on three other sets (`platoon` setting, every window of each set)"
    about: >-
      `python evaluate.py runs_dir=multirun/peer30 data=<set> eval.setting=platoon
      eval.split=test eval.horizons=[1,5,10,20,50]`, the whole set as the test split
      (`split.method: all_test`). (a) `zeroshot_ngsim_i80_pairs_late`: the NGSIM I-80
      leader-follower pairs of 5:00-5:15 and 5:15-5:30 pm, without every pair that has a
      vehicle of the platoon set (some platoons come from 5:00-5:15 pm: their vehicle ids
      and speeds match), byte-identical and overlapping copies dropped: 189 pairs.
      (b) `zeroshot_openacc_astazero`: the 10 OpenACC AstaZero test-track runs (8 with ACC
      followers, 2 human-driven), lengths from the vehicle makes. (c)
      `zeroshot_ngsim_coifman_li`: chains of at least 10 s from the Coifman-Li
      re-extraction (feet to SI, 4.5 m lengths, links to a leader in another lane or with a
      net gap <= 0 dropped, overlapping platoons dropped; the same 4:00-4:15 pm traffic as
      most platoons, so it tests another extraction rather than unseen drivers). Each set
      was read once with the runs of this group.
    combine:
      "(a) NGSIM pairs 5:00-5:30 pm":
        evaluate: python evaluate.py runs_dir=multirun/peer30 data=zeroshot_ngsim_i80_pairs_late eval.setting=platoon eval.split=test eval.horizons=[1,5,10,20,50] eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/zeroshot-ngsim-pairs-late
        eval_dir: multirun/peer30/eval/zeroshot-ngsim-pairs-late
      "(b) OpenACC AstaZero":
        evaluate: python evaluate.py runs_dir=multirun/peer30 data=zeroshot_openacc_astazero eval.setting=platoon eval.split=test eval.horizons=[1,5,10,20,50] eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/zeroshot-openacc-astazero
        eval_dir: multirun/peer30/eval/zeroshot-openacc-astazero
      "(c) Coifman-Li":
        evaluate: python evaluate.py runs_dir=multirun/peer30 data=zeroshot_ngsim_coifman_li eval.setting=platoon eval.split=test eval.horizons=[1,5,10,20,50] eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/zeroshot-coifman-li
        eval_dir: multirun/peer30/eval/zeroshot-coifman-li
    tables: [speed_rmse, gap_rmse]
    columns: [h=1, h=5, h=10, h=20, h=50]
    compare: {model: cpidlm, metric: speed_rmse, columns: [h=1, h=5, h=10, h=20, h=50], deterministic: [idm]}
    digits: 4
  - id: robust_stability
    status: final
    reader_include: [0]   # RESULTS.md: the default (guard on); the log has both
    title: "30 s closed loop: every follower of every test platoon of the peer split driven by the model for 300 steps"
    about: >-
      `python -m cpidlm.simulation.stability runs_dir=multirun/peer30 steps=300 split=test`
      (`cpidlm/simulation/stability.py`): each follower starts from its first 5 s of
      recorded history and is then driven by the model, re-encoding its own simulated
      history, behind the recorded front vehicle, which holds its last recorded speed beyond
      its recording. A collision is a net gap <= 0; divergence is a non-finite state or a
      follower speed outside [0, 1.5 x the platoon's highest recorded speed]. Every model
      predicts through the rollout's collision guard (no follower within 0.1 m of the
      vehicle ahead, `cpidlm/physics/rollout.py`), as in every table; `guarded` counts the
      runs x platoons in which it held a follower back, `guarded_steps` the follower-steps:
      what the model, left alone, would have driven into the vehicle ahead. The second
      table is the same check with the guard off (`guard=false`): the models' own
      collisions. Constant speed and constant acceleration are not driver models (they never
      react to the gap) and are listed for comparison only; constant acceleration also
      leaves the speed range.
    command: python -m cpidlm.simulation.stability runs_dir=multirun/peer30 steps=300 split=test   # and guard=false
    include: [results/stability/peer30-test-300steps.md, results/stability/peer30-test-300steps-unguarded.md]
    include_source: [multirun/peer30/stability/test-300steps/tables.md, multirun/peer30/stability/test-300steps-unguarded/tables.md]
  - id: robust_val_training
    status: validation
    title: "Robustness choices on validation (1): how CPIDLM and the LSTM are trained, `platoon` setting on the peer split's validation platoons, seed 0"
    about: >-
      The choices behind the default CPIDLM, made on the validation platoons of the peer
      split (0.2 of its training platoons, whole vehicle groups), never its test platoons:
      the training horizon (20 steps, the earlier peer configuration, against all 50), and
      two kinds of measurement-noise augmentation on top of the 50 steps:
      `train.augment.position_noise=0.3` (half of the training windows get white position
      noise of a std up to 0.3 m, scored relative to constant speed on the same inputs) and
      `train.augment={position_noise: 0.5, probability: 0.3, levels: [0.1, 0.3, 0.5],
      smoother: {method: kalman, jerk_noise: 1.0}}` (30 % of the windows get noise of one of
      three levels, then smoothed as the evaluation smooths them; CPIDLM also with
      `+model.net.initial_acceleration={history: 10, hidden: 32}`, a learned correction of
      the measured present acceleration). Both augmentations cost CPIDLM accuracy on clean
      inputs at every horizon and changed little on noisy, smoothed ones (next table), so
      the default trains on clean windows over 50 steps. Training commands: `python train.py
      experiment=peer model=<cpidlm|lstm> seed=0 <overrides>
      hydra.run.dir=multirun/peer30_val/<f20|f50|aug03|augk>/<model>_seed0` (f20:
      `train.future=20 train.objective.horizons=[1,5,10,20]`).
    combine:
      "trained on 20 steps":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f20 eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f20/eval/platoon-val
        eval_dir: multirun/peer30_val/f20/eval/platoon-val
      "50 steps (the default)":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val
        eval_dir: multirun/peer30_val/f50/eval/platoon-val
      "50 steps + noise augmentation":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/aug03 eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.figures.enabled=false eval.out_dir=multirun/peer30_val/aug03/eval/platoon-val
        eval_dir: multirun/peer30_val/aug03/eval/platoon-val
      "50 steps + smoothed-noise augmentation":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/augk eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.figures.enabled=false eval.out_dir=multirun/peer30_val/augk/eval/platoon-val
        eval_dir: multirun/peer30_val/augk/eval/platoon-val
    tables: [speed_rmse, gap_rmse]
    columns: [h=10, h=20, h=50]
  - id: robust_val_noisy
    status: validation
    title: "Robustness choices on validation (2): the same runs on noisy, smoothed histories (0.5 m position noise, Kalman smoother with jerk_noise 0.3)"
    about: >-
      The runs of the previous table, every history with 0.5 m of white position noise and
      then smoothed within its window (`eval.inputs.position_noise=0.5
      eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}`).
    combine:
      "trained on 20 steps":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f20 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f20/eval/platoon-val-noise0.5-kalman
        eval_dir: multirun/peer30_val/f20/eval/platoon-val-noise0.5-kalman
      "50 steps (the default)":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman
      "50 steps + noise augmentation":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/aug03 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/aug03/eval/platoon-val-noise0.5-kalman
        eval_dir: multirun/peer30_val/aug03/eval/platoon-val-noise0.5-kalman
      "50 steps + smoothed-noise augmentation":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/augk eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/augk/eval/platoon-val-noise0.5-kalman
        eval_dir: multirun/peer30_val/augk/eval/platoon-val-noise0.5-kalman
    tables: [speed_rmse]
    columns: [h=1, h=10, h=50]
  - id: robust_val_smoother
    status: validation
    title: "Robustness choices on validation (3): the Kalman smoother's jerk_noise for raw inputs (0.5 m position noise; the default CPIDLM and LSTM runs, seed 0)"
    about: >-
      The smoother of the noise tables, `eval.inputs.smoother={method:kalman,
      position_noise:0.5, jerk_noise:<q>}`, for four process-noise intensities q (m/s^3):
      0.3 gave the lowest errors for every model and reference row at h = 10 and 50.
    combine:
      "jerk_noise 0.1":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.1}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q0.1
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q0.1
      "jerk_noise 0.3":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q0.3
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q0.3
      "jerk_noise 1.0":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:1.0}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q1.0
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q1.0
      "jerk_noise 3.0":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:3.0}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q3.0
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman-q3.0
    tables: [speed_rmse]
    columns: [h=1, h=10, h=50]
  - id: robust_val_objective
    status: validation
    title: "Robustness choices on validation (4): CPIDLM's objective horizons, three seeds (`platoon` setting, the peer split's validation platoons)"
    about: >-
      The default CPIDLM and LSTM (objective horizons 1, 5, 10, 20, 30, 50 of
      `cpidlm/configs/train/default.yaml`; their runs are those of `multirun/peer30`) against the
      same models with the short horizons weighted more,
      `train.objective.horizons=[1,2,5,10,20,50]` (`python train.py experiment=peer
      model=<cpidlm|lstm> seed=<0|1|2> train.objective.horizons=[1,2,5,10,20,50]
      hydra.run.dir=multirun/peer30_val/short_weighted/<model>_seed<seed>`), after the test
      tables above were made: a candidate for the next configuration, not yet adopted (it
      would change the objective of every model) and not read on any test split.
    combine:
      "default horizons":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/obj_default eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer30_val/obj_default/eval/platoon-val
        eval_dir: multirun/peer30_val/obj_default/eval/platoon-val
      "horizons 1, 2, 5, 10, 20, 50":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/short_weighted eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer30_val/short_weighted/eval/platoon-val
        eval_dir: multirun/peer30_val/short_weighted/eval/platoon-val
    tables: [speed_rmse, gap_rmse]
    columns: [h=1, h=10, h=20, h=50]
    digits: 4
  - id: robust_val_guard
    status: validation
    title: "Robustness choices on validation (5): the rollout's collision guard on (the default) and off, the peer runs on the peer split's validation platoons"
    about: >-
      The integrator holds back any follower that a step would bring within 0.1 m of the
      vehicle ahead (`cpidlm/physics/rollout.py`, `eval.guard`). Over h <= 50 it acts in
      few windows of a trained model (most for the Transformer) and many of constant speed
      and constant acceleration, which never brake for the gap; it leaves h = 10 unchanged
      and lowers the gap error at h = 50 of every model it acts for (means over seeds),
      while the speed error at h = 50 moves by at most 1.1 % either way (CPIDLM by
      0.0002 m/s). It is on by default; the closed-loop table above counts where it acted
      over 30 s.
    combine:
      "guard on (the default)":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.split=val eval.setting=platoon eval.horizons=[10,50] eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-val
        eval_dir: multirun/peer30/eval/platoon-val
      "guard off":
        evaluate: python evaluate.py runs_dir=multirun/peer30 eval.split=val eval.setting=platoon eval.horizons=[10,50] eval.guard=false eval.figures.enabled=false eval.out_dir=multirun/peer30/eval/platoon-val-unguarded
        eval_dir: multirun/peer30/eval/platoon-val-unguarded
    tables: [speed_rmse, gap_rmse]
    columns: [h=10, h=50]
  - id: robust_val_auto_smoother
    status: validation
    title: "Robustness choices on validation (6): the default smoother, which estimates each window's noise, against the smoother told the true noise (the 50-step CPIDLM and LSTM, seed 0)"
    about: >-
      `eval.inputs.smoother={method:kalman,position_noise:auto,jerk_noise:0.3}` (the
      default) estimates each window's white position noise from the third differences of
      its history positions and smooths the windows estimated above 0.003 m (or with speeds
      or accelerations off their positions' differences) told that estimate, rounded to
      0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1 or 2 m; on clean histories it smooths no
      window (the first table of this group is unchanged by it).
    combine:
      "0.1 m, estimated (the default)":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.1 eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.1
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.1
      "0.1 m, told 0.1 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.1 "eval.inputs.smoother={method:kalman,position_noise:0.1,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.1-kalman
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.1-kalman
      "0.3 m, estimated (the default)":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.3 eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.3
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.3
      "0.3 m, told 0.3 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.3 "eval.inputs.smoother={method:kalman,position_noise:0.3,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.3-kalman
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.3-kalman
      "0.5 m, estimated (the default)":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5
      "0.5 m, told 0.5 m":
        evaluate: python evaluate.py runs_dir=multirun/peer30_val/f50 eval.split=val eval.setting=platoon eval.horizons=[1,10,50] eval.inputs.position_noise=0.5 "eval.inputs.smoother={method:kalman,position_noise:0.5,jerk_noise:0.3}" eval.figures.enabled=false eval.out_dir=multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman
        eval_dir: multirun/peer30_val/f50/eval/platoon-val-noise0.5-kalman
    tables: [speed_rmse]
    columns: [h=1, h=10, h=50]
  - id: robust_val_weight_average_pair
    status: validation
    title: "Robustness choices on validation (7): a moving average of CPIDLM's weights, three seeds (`pair` setting, stride 1, the peer split's validation platoons)"
    about: >-
      A moving average of the weights (`train.weight_average=0.99`, decay per optimiser
      step; validation, the best checkpoint and early stopping read the averaged weights,
      `cpidlm/training/averaging.py`), alone and with the short horizons weighted more
      (`train.objective.horizons=[1,2,5,10,20,50]`), against the default CPIDLM:
      `python train.py experiment=peer model=cpidlm seed=<0|1|2> [train.weight_average=0.99]
      [train.objective.horizons=[1,2,5,10,20,50]]
      hydra.run.dir=multirun/peer34_val/<default|wa|wa_short>/cpidlm_seed<seed>`, three
      seeds each, validation platoons only. The average alone changes nothing beyond the
      seed spread (pair K = 10: 0.0685 against 0.0682); with the short horizons the pair
      K = 10 and 20 errors fall by 1.6 % and the platoon h = 50 error rises by 0.9 %, the
      gain the short horizons gave without the average (section (4)). Neither is adopted:
      scaled to the test split, 1.6 % would bring the learned-leader K = 10 of 0.0754 to
      about 0.074, still above the paper code's 0.072. No test split was read.
    combine:
      "default":
        evaluate: python evaluate.py runs_dir=multirun/peer34_val/default eval.split=val eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer34_val/default/eval/pair-val
        eval_dir: multirun/peer34_val/default/eval/pair-val
      "weight average 0.99":
        evaluate: python evaluate.py runs_dir=multirun/peer34_val/wa eval.split=val eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer34_val/wa/eval/pair-val
        eval_dir: multirun/peer34_val/wa/eval/pair-val
      "weight average 0.99, horizons 1, 2, 5, 10, 20, 50":
        evaluate: python evaluate.py runs_dir=multirun/peer34_val/wa_short eval.split=val eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer34_val/wa_short/eval/pair-val
        eval_dir: multirun/peer34_val/wa_short/eval/pair-val
    tables: [speed_rmse, gap_rmse]
    columns: [h=1, h=10, h=20]
    digits: 4
  - id: robust_val_weight_average_platoon
    status: validation
    title: "Robustness choices on validation (8): the same runs in the `platoon` setting, h = 1 ... 50 (the peer split's validation platoons)"
    about: >-
      The runs of section (7), every follower of the validation platoons predicted behind
      the recorded front vehicle.
    combine:
      "default":
        evaluate: python evaluate.py runs_dir=multirun/peer34_val/default eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer34_val/default/eval/platoon-val
        eval_dir: multirun/peer34_val/default/eval/platoon-val
      "weight average 0.99":
        evaluate: python evaluate.py runs_dir=multirun/peer34_val/wa eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer34_val/wa/eval/platoon-val
        eval_dir: multirun/peer34_val/wa/eval/platoon-val
      "weight average 0.99, horizons 1, 2, 5, 10, 20, 50":
        evaluate: python evaluate.py runs_dir=multirun/peer34_val/wa_short eval.split=val eval.setting=platoon eval.horizons=[1,5,10,20,30,50] eval.reference_rows=false eval.figures.enabled=false eval.out_dir=multirun/peer34_val/wa_short/eval/platoon-val
        eval_dir: multirun/peer34_val/wa_short/eval/platoon-val
    tables: [speed_rmse, gap_rmse]
    columns: [h=1, h=10, h=50]
    digits: 4
  - id: peer
    status: superseded
    title: "The peer comparison, earlier configuration (CPIDLM-H trained on the 20 steps the comparison reads): follower speed RMSE (m/s) pooled over steps 1..K on every pair window (stride 1) of the peer split's 15 test platoons"
    about: >-
      Trained on the 23 training platoons of `cpidlm/splits/ngsim-i80-platoons-peer.json`
      (validation: 0.2 of them by vehicle groups), `experiment=peer` (trained on the 20
      steps the comparison reads). The CPIDLM paper's public code, measured on the same
      windows with its own learned leader model, gave 0.072 at K = 10 and 0.221 at K = 20
      (its CGAT-LSTM-IDM branch alone 0.088, its liquid branch alone 0.076 at K = 10);
      training it took 33-54 min on one CPU thread. CPIDLM here is
      `cpidlm/configs/model/cpidlm_h.yaml`: the data branch's highway (a ridge forecast from
      relative inputs plus a small network that learns what is not linear) and the gate
      bound k_max 1.0, chosen on this split's validation platoons (next sections), trained
      while the causal configs pinned SAM's adversarial graph (the default graph the config
      uses now gives the `cpidlm_h_sam` rows of the graph ablation below); the LSTM is the
      plain baseline of `cpidlm/configs/model/lstm.yaml`. Three seeds each (mean ± sample std), and
      each model's seed ensemble (`eval.ensemble=true`: the mean trajectory of its three
      runs, three trainings). The test platoons were read once with this configuration.
      The tuned settings of the tables above are not used on this split: they were chosen
      on the group split's validation platoons, two of which are test platoons here.
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_nonlinear eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/peer_nonlinear/eval/pair-test
        eval_dir: multirun/peer_nonlinear/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_nonlinear eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/peer_nonlinear/eval/pair-predicted-leader-test
        eval_dir: multirun/peer_nonlinear/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=5, h=10, h=20]
    digits: 4
    training_times: true
  - id: peer_all
    status: superseded
    title: "The peer comparison for every model: follower speed RMSE (m/s) pooled over steps 1..K on every pair window (stride 1) of the peer split's 15 test platoons, three seeds each"
    about: >-
      `python train.py experiment=peer model=<model> seed=<seed>
      hydra.run.dir=multirun/peer_all/<model>_seed<seed>`: CPIDLM-H (the choices made on
      this split's validation platoons, since then CPIDLM's defaults: `cpidlm_h` is
      `cpidlm` under the name of the runs that chose them, and its runs repeat CPIDLM's
      value for value, training being deterministic per seed), CPIDLM and every model of the tables with its own
      config in `cpidlm/configs/model/`, not the tuned settings (their searches read the group
      split's validation platoons, two of which are test platoons here), on the current
      defaults (the causal models with the SAM graph of their configs). Mean ± sample std over seeds
      0-2; the calibrated IDM is deterministic. The CPIDLM paper's public code, measured on
      the same windows with its own learned leader model: 0.072 at K = 10, 0.221 at K = 20.
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_all eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.out_dir=multirun/peer_all/eval/pair-test
        eval_dir: multirun/peer_all/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_all eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.out_dir=multirun/peer_all/eval/pair-predicted-leader-test
        eval_dir: multirun/peer_all/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=5, h=10, h=20]
    digits: 4
    compare: {model: cpidlm, metric: speed_rmse, columns: [h=5, h=10, h=20],
              deterministic: [idm], same_as: [cpidlm_h]}
    ablations:
      metric: speed_rmse
      columns: [h=5, h=10, h=20]
      pairs:
        - [cpidlm, cpidlm_t, "the liquid network (against a Transformer)"]
        - [cpidlm, cpidlm_l, "the liquid network (against an LSTM)"]
        - [cpidlm, cpidlm_a, "the adaptive gate (against one fixed k)"]
        - [cpidlm, cpl_idm, "the data branch (against CPL-IDM, physics alone)"]
        - [cpl_idm, pl_idm, "the causal graph (against none)"]
        - [cpl_idm, cpl_idm_r, "SAM's graph (against a random one)"]
        - [cpl_idm, cpl_idm_p, "SAM's graph (against a permuted one)"]
    training_times: true
  - id: peer_graphs
    status: superseded
    title: "The causal graph ablation on the peer split's test platoons: CPIDLM-H with five CGAT priors, three seeds each (`pair` with the true and the learned leader, stride 1; speed RMSE pooled over steps 1..K)"
    about: >-
      `python train.py experiment=peer model=cpidlm_h model.name=cpidlm_h_<graph>
      model.net.physics.causal=<graph> seed=<0, 1, 2>
      hydra.run.dir=multirun/peer_graphs/<graph>_seed<seed>`. `sam`: the graph of SAM's
      default settings on the 18 training platoons (section "SAM's sample settings"); `random`:
      its edge strengths on random entries; `permuted`: its variables relabelled; `full`:
      every edge; `empty`: none (each variable attends to itself only). The graph acts in the
      physics branch (its IDM parameters come from the CGAT-LSTM), so the rows of that branch
      alone are shown too. Each configuration's test platoons were read once.
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_graphs eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics] eval.out_dir=multirun/peer_graphs/eval/pair-test
        eval_dir: multirun/peer_graphs/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_graphs eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics] eval.out_dir=multirun/peer_graphs/eval/pair-predicted-leader-test
        eval_dir: multirun/peer_graphs/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=10, h=20]
    digits: 4
    training_times: true
  - id: peer_nonlinear_choice
    status: validation
    title: "The highway's nonlinear part, chosen on the peer split's validation platoons (`experiment=peer`, seeds 0 and 1 and their mean trajectory; pair, stride 1; speed RMSE pooled over steps 1..K)"
    about: >-
      `cpidlm_h` with the linear highway alone and with its nonlinear part at three sizes
      (`model.net.data_branch.highway.hidden` / `dropout`); the chosen one is the default.
      The test platoons were not read for these runs.
    combine:
      "linear only":
        evaluate: python evaluate.py runs_dir=multirun/peer_f20 eval.setting=pair eval.split=val eval.stride=1 eval.horizons=[1,5,10,20] eval.ensemble=true eval.branches=[physics,data] eval.out_dir=multirun/peer_f20/eval/pair-val
        eval_dir: multirun/peer_f20/eval/pair-val
      "64 units, dropout 0.1":
        evaluate: python evaluate.py runs_dir=multirun/peer_nl64d1 eval.setting=pair eval.split=val eval.stride=1 eval.horizons=[1,5,10,20] eval.ensemble=true eval.branches=[physics,data] eval.out_dir=multirun/peer_nl64d1/eval/pair-val
        eval_dir: multirun/peer_nl64d1/eval/pair-val
      "64 units, dropout 0.2":
        evaluate: python evaluate.py runs_dir=multirun/peer_nl64 eval.setting=pair eval.split=val eval.stride=1 eval.horizons=[1,5,10,20] eval.ensemble=true eval.branches=[physics,data] eval.out_dir=multirun/peer_nl64/eval/pair-val
        eval_dir: multirun/peer_nl64/eval/pair-val
      "128 units, dropout 0.3 (chosen)":
        evaluate: python evaluate.py runs_dir=multirun/peer_nl128 eval.setting=pair eval.split=val eval.stride=1 eval.horizons=[1,5,10,20] eval.ensemble=true eval.branches=[physics,data] eval.out_dir=multirun/peer_nl128/eval/pair-val
        eval_dir: multirun/peer_nl128/eval/pair-val
    tables: [speed_rmse]
    columns: [h=10, h=20]
    digits: 4
  - id: peer_linear
    status: superseded
    title: "The peer comparison with the linear highway alone, trained on F = 50 steps (the previous configuration): follower speed RMSE (m/s) pooled over steps 1..K on every pair window (stride 1) of the peer split's 15 test platoons"
    about: >-
      Trained on the 23 training platoons of `cpidlm/splits/ngsim-i80-platoons-peer.json`
      (validation: 0.2 of them by vehicle groups), `experiment=peer`. The CPIDLM paper's public
      code, measured on the same windows with its own learned leader model, gave 0.072 at
      K = 10 and 0.221 at K = 20 (its CGAT-LSTM-IDM branch alone 0.088, its liquid branch
      alone 0.076 at K = 10); training it took 33-54 min on one CPU thread. CPIDLM here is
      `cpidlm/configs/model/cpidlm_h.yaml`: the data branch's linear highway with relative inputs and
      the gate bound k_max 1.0, chosen on this split's validation platoons (next sections);
      the LSTM is the plain baseline of `cpidlm/configs/model/lstm.yaml`. Three seeds each (mean ±
      sample std), and each model's seed ensemble (`eval.ensemble=true`: the mean trajectory
      of its three runs, three trainings). The test platoons were read once with this
      configuration.
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_relative eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/peer_relative/eval/pair-test
        eval_dir: multirun/peer_relative/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_relative eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/peer_relative/eval/pair-predicted-leader-test
        eval_dir: multirun/peer_relative/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=5, h=10, h=20]
    digits: 4
    training_times: true
  - id: peer_levels
    status: superseded
    title: "The peer comparison with the highway's earlier level inputs (seed 0): follower speed RMSE (m/s) pooled over steps 1..K on every pair window (stride 1) of the peer split's 15 test platoons"
    about: >-
      The same windows and protocol, with `cpidlm_h` as it was before its highway read
      relative inputs (`model.net.data_branch.highway.inputs=levels`), and the LSTM's seed 0.
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_highway eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.out_dir=multirun/peer_highway/eval/pair-test
        eval_dir: multirun/peer_highway/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer_highway eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.out_dir=multirun/peer_highway/eval/pair-predicted-leader-test
        eval_dir: multirun/peer_highway/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=5, h=10, h=20]
  - id: peer_previous
    status: superseded
    title: "The peer comparison with the default CPIDLM (no highway, k_max 0.4): follower speed RMSE (m/s) pooled over steps 1..K on every pair window (stride 1) of the peer split's 15 test platoons"
    about: >-
      The same windows and protocol as the section above, with the default
      `cpidlm/configs/model/cpidlm.yaml` (seed 0, `multirun/peer`).
    combine:
      "true leader":
        evaluate: python evaluate.py runs_dir=multirun/peer eval.setting=pair eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.out_dir=multirun/peer/eval/pair-test
        eval_dir: multirun/peer/eval/pair-test
      "learned leader":
        evaluate: python evaluate.py runs_dir=multirun/peer eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.out_dir=multirun/peer/eval/pair-predicted-leader-test
        eval_dir: multirun/peer/eval/pair-predicted-leader-test
    tables: [speed_rmse]
    columns: [h=1, h=5, h=10, h=20]
  - id: peer_leader
    status: superseded
    title: "The learned leader model (paper eq. 1) on the peer split's test platoons: the leader's own speed RMSE (m/s), pooled over steps 1..h"
    evaluate: python evaluate.py runs_dir=multirun/peer_relative eval.setting=pair-predicted-leader eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20] eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/peer_relative/eval/pair-predicted-leader-test
    eval_dir: multirun/peer_relative/eval/pair-predicted-leader-test
    tables: [leader_model_rmse]
    counts: false   # leader models, not training runs
    table_titles: {leader_model_rmse: "leader speed RMSE, m/s (learned: `python -m cpidlm.training.leader experiment=peer`)"}
    columns: [speed h=1, speed h=5, speed h=10, speed h=20]
  - id: accuracy_choices
    status: validation
    title: "Choices made on the peer split's validation platoons (CPIDLM unless named, seed 0; speed RMSE pooled over steps 1..h)"
    about: >-
      Score: the horizon-balanced objective on validation (mean over h = 1, 5, 10, 20, 30, 50
      of pooled MSE / constant acceleration's, speed plus gap; lower is better; the F = 20 run
      averages h = 1, 5, 10, 20 only, so its score is not comparable). The test platoons were
      read only with the chosen configuration. The runs with and without the cosine decay
      started in the same second and shared one run folder (since fixed: run folders are now
      named to the microsecond); the folder holds the cosine run's checkpoint and summary, the
      constant-rate run was repeated.
    horizons: [1, 5, 10, 20, 50]
    validation_runs:
      "8 epochs, stride 2 (the earlier budget)": outputs/runs/2026-12-17_04-33-33_ngsim_i80_platoons_cpidlm
      "20 epochs, stride 1, cosine learning rate": outputs/runs/2026-12-17_04-46-54_ngsim_i80_platoons_cpidlm
      "20 epochs, stride 1, constant learning rate": outputs/runs/2026-12-17_04-57-05-171449_ngsim_i80_platoons_cpidlm
      "cosine + acceleration ahead": outputs/runs/2026-12-17_04-53-02_ngsim_i80_platoons_cpidlm
      "cosine + acceleration ahead + residual output": outputs/runs/2026-12-17_05-03-28-011013_ngsim_i80_platoons_cpidlm
      "constant + acceleration ahead + residual output (chosen)": outputs/runs/2026-12-17_05-03-49-595448_ngsim_i80_platoons_cpidlm
      "chosen, trained on F = 20 steps only": outputs/runs/2026-12-17_05-12-00-361310_ngsim_i80_platoons_cpidlm
      "chosen, gate bound k_max 1.0 (the gate sits at its bound 0.4)": outputs/runs/peer_cpidlm_kmax1_seed0
      "chosen + data-branch highway (k_max 0.4)": outputs/runs/peer_cpidlm_hw_seed0
      "chosen + data-branch highway (level inputs) + k_max 1.0": multirun/peer_highway/cpidlm_seed0
      "cpidlm_h: highway with relative inputs + k_max 1.0 (chosen), seed 0": multirun/peer_relative/cpidlm_h_seed0
      "cpidlm_h, seed 1": multirun/peer_relative/cpidlm_h_seed1
      "cpidlm_h, highway held at its fit, seed 0": outputs/runs/peer_cpidlm_h_fixed_seed0
      "cpidlm_h, highway held at its fit, seed 1": outputs/runs/peer_cpidlm_h_fixed_seed1
      "lstm baseline (for reference)": multirun/peer_highway/lstm_seed0
      "lstm + acceleration ahead + residual output": outputs/runs/peer_lstm_ar_seed0
      "lstm + acceleration ahead + residual output + highway": outputs/runs/peer_lstm_hw_seed0
  - id: objective_choice
    status: validation
    title: "The training objective, chosen on the group split's validation platoons (LSTM, seed 0, `experiment=paper`; speed RMSE pooled over steps 1..h)"
    about: >-
      `horizon_balanced` (the default, `cpidlm/configs/train/default.yaml`) against the plain mean over
      the 50 steps (`train.objective.kind=mean`), both selecting the best epoch with their own
      score (so the score columns are not comparable with each other).
    horizons: [1, 5, 10, 20, 30, 50]
    validation_runs:
      "horizon_balanced": multirun/table2/lstm_seed0
      "mean over steps": outputs/runs/lstm_objective_mean_seed0
  - id: highway_group_choice
    status: validation
    title: "The data branch's highway on the group split's validation platoons (`experiment=paper`; speed RMSE pooled over steps 1..h)"
    about: >-
      CPIDLM (the default) against CPIDLM-H (`cpidlm/configs/model/cpidlm_h.yaml`: the linear highway
      and k_max 1.0), each seed selecting its best epoch by the validation score; CPIDLM-H
      first with the highway's earlier level inputs, then with its relative inputs, then with
      its nonlinear part too (the current `cpidlm_h`).
    horizons: [1, 5, 10, 20, 30, 50]
    validation_runs:
      "cpidlm, seed 0": multirun/table2/cpidlm_seed0
      "cpidlm, seed 1": multirun/table2/cpidlm_seed1
      "cpidlm, seed 2": multirun/table2/cpidlm_seed2
      "cpidlm_h, level inputs, seed 0": multirun/table2_highway/cpidlm_seed0
      "cpidlm_h, level inputs, seed 1": multirun/table2_highway/cpidlm_seed1
      "cpidlm_h, level inputs, seed 2": multirun/table2_highway/cpidlm_seed2
      "cpidlm_h, relative inputs, seed 0": multirun/table2_relative/cpidlm_h_seed0
      "cpidlm_h, relative inputs, seed 1": multirun/table2_relative/cpidlm_h_seed1
      "cpidlm_h, relative inputs, seed 2": multirun/table2_relative/cpidlm_h_seed2
      "cpidlm_h, relative inputs + nonlinear part (current), seed 0": multirun/table2_nonlinear/cpidlm_h_seed0
      "cpidlm_h, relative inputs + nonlinear part (current), seed 1": multirun/table2_nonlinear/cpidlm_h_seed1
      "cpidlm_h, relative inputs + nonlinear part (current), seed 2": multirun/table2_nonlinear/cpidlm_h_seed2
  - id: highway_group_test
    status: superseded
    title: "CPIDLM-H with the linear highway alone (relative inputs) on the group split's test platoons: speed and gap RMSE pooled over steps 1..h, three seeds and their ensemble"
    about: >-
      `python train.py experiment=paper model=cpidlm_h seed=<0, 1, 2>
      model.net.data_branch.highway.hidden=0
      hydra.run.dir=multirun/table2_relative/cpidlm_h_seed<seed>`, read once after the
      validation table above; the default CPIDLM's rows on the same windows are in the
      Table 1 and Table 2 sections.
    combine:
      "platoon":
        evaluate: python evaluate.py runs_dir=multirun/table2_relative eval.setting=platoon eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/table2_relative/eval/platoon-test
        eval_dir: multirun/table2_relative/eval/platoon-test
    tables: [speed_rmse, gap_rmse]
    columns: [h=5, h=10, h=20, h=30, h=50]
    training_times: true
  - id: highway_group_test_pair
    status: superseded
    title: "CPIDLM-H on the group split's test platoons, `pair` setting, h = 1"
    evaluate: python evaluate.py runs_dir=multirun/table2_relative eval.setting=pair eval.branches=[physics,data] eval.ensemble=true eval.out_dir=multirun/table2_relative/eval/pair-test
    eval_dir: multirun/table2_relative/eval/pair-test
    tables: [speed_rmse, gap_rmse]
    columns: [h=1]
    digits: 4
  - id: nonlinear_group_test
    status: superseded
    title: "CPIDLM-H (the highway with its nonlinear part, the current `cpidlm_h`) on the group split's test platoons: speed and gap RMSE pooled over steps 1..h, three seeds and their ensemble"
    about: >-
      `python train.py experiment=paper model=cpidlm_h seed=<0, 1, 2>
      hydra.run.dir=multirun/table2_nonlinear/cpidlm_h_seed<seed>` (with the adversarial SAM
      graph the causal configs were pinned to then), read once after the validation table
      above; the default CPIDLM's rows on the same windows are in the Table 1 and Table 2
      sections.
    combine:
      "platoon":
        evaluate: python evaluate.py runs_dir=multirun/table2_nonlinear eval.setting=platoon eval.branches=[physics,data] eval.ensemble=true
        eval_dir: multirun/table2_nonlinear/eval/platoon-test
    tables: [speed_rmse, gap_rmse]
    columns: [h=5, h=10, h=20, h=30, h=50]
    training_times: true
  - id: nonlinear_group_test_pair
    status: superseded
    title: "CPIDLM-H (the current `cpidlm_h`) on the group split's test platoons, `pair` setting, h = 1"
    evaluate: python evaluate.py runs_dir=multirun/table2_nonlinear eval.setting=pair eval.branches=[physics,data] eval.ensemble=true
    eval_dir: multirun/table2_nonlinear/eval/pair-test
    tables: [speed_rmse, gap_rmse]
    columns: [h=1]
    digits: 4
  - id: table2_predicted_leader
    status: final
    reader_tables: [speed_rmse]
    title: "`platoon-predicted-leader` setting: the leader predicted by the learned leader model (paper eq. 1), its history only"
    about: >-
      The leader model is trained on every vehicle of the group split's training platoons
      and selected on its validation platoons (`python -m cpidlm.training.leader
      experiment=paper hydra.run.dir=outputs/leaders/paper`); the followers are predicted
      behind its forecast instead of the recorded leader.
    evaluate: python evaluate.py runs_dir=multirun/tables eval.setting=platoon-predicted-leader eval.leader_model=outputs/leaders/paper eval.out_dir=multirun/tables/eval/platoon-predicted-leader-test
    eval_dir: multirun/tables/eval/platoon-predicted-leader-test
    tables: [speed_rmse, gap_rmse]
    columns: [h=5, h=10, h=20, h=30, h=50]
  - id: table3
    status: final
    reader_tables: [speed_rmse]
    title: "Table 3 analogue: `platoon` setting on the oscillation windows of the test split"
    evaluate: python evaluate.py runs_dir=multirun/tables eval.setting=platoon eval.regime=oscillation
    eval_dir: multirun/tables/eval/platoon-test-oscillation
    tables: [speed_rmse, gap_rmse]
    columns: [h=5, h=10, h=15, h=20, h=25, h=30, h=50]
  - id: generalization
    status: final
    reader_tables: [speed_rmse]
    title: "Generalization: NGSIM-trained models on OpenACC's human-driven runs, fine-tuned with 0 %, 50 % and 100 % of their training period (`platoon` setting, test period)"
    combine:
      "0 %":
        evaluate: python evaluate.py runs_dir=multirun/tables dataset=openacc_human eval.setting=platoon eval.figures.enabled=false eval.out_dir=multirun/generalization/eval/f0.0
        eval_dir: multirun/generalization/eval/f0.0
      "50 %":
        evaluate: python evaluate.py "runs=[multirun/generalization/*_f0.5_seed*]" eval.setting=platoon eval.figures.enabled=false eval.out_dir=multirun/generalization/eval/f0.5
        eval_dir: multirun/generalization/eval/f0.5
      "100 %":
        evaluate: python evaluate.py "runs=[multirun/generalization/*_f1.0_seed*]" eval.setting=platoon eval.figures.enabled=false eval.out_dir=multirun/generalization/eval/f1.0
        eval_dir: multirun/generalization/eval/f1.0
    train: >-
      python train.py -m experiment=generalization (the 16 tuned models, seeds 0-2, each
      from its own NGSIM run of multirun/tables); python train.py
      experiment=generalization model=idm seed=0 data.train_fraction=<0.5|1.0>
      +model.net.physics.calibration.data.window=600
      hydra.run.dir=multirun/generalization/idm_f<0.5|1.0>_seed0 (the calibrated IDM has no weights to
      fine-tune: it is recalibrated on the fraction's training period, simulating 60 s
      windows from their recorded initial states; whole 9-minute trajectories made DIRECT
      take over 15 minutes). Budget: 3 epochs of 6.7k windows (stride 10), Adam 1e-3 for
      every model, from the NGSIM run of the same model and seed; 50 % is one of the two
      runs' training periods.
    tables: [speed_rmse, gap_rmse]
    columns: [h=20, h=50]
  - id: simulation
    status: final
    title: "Closed-loop platoon simulation (paper Fig. 10): the leader on its recording, each follower from 5 s of recorded history, then driven by the model for the rest of the recording"
    evaluate: >-
      python simulate.py "runs={cpidlm:multirun/tables/cpidlm_seed0,lstm:multirun/tables/lstm_seed0}"
      "exported={cpidlm_exported:multirun/tables/cpidlm_seed0}"
      (after python export.py run=multirun/tables/cpidlm_seed0)
    eval_dir: outputs/simulation/ngsim_i80_platoons-66_74_60_84_100_107
    tables: [errors]
    table_titles: {errors: "errors over the simulated part, all followers (speed m/s, gap and position m)"}
    columns: [speed_rmse, gap_rmse, position_rmse]
    figures: [platoon.png]
  - id: sumo_recorded
    status: final
    title: "Online driving in SUMO behind the recorded leader: SUMO against the project's closed loop, every test platoon of the peer split"
    about: >-
      `python -m cpidlm.simulation.sumo_online scenario=recorded runs_dir=multirun/peer33`
      (`cpidlm/simulation/sumo_recorded.py`): each run (`experiment=peer`, the default
      CPIDLM and the LSTM with three seeds, the calibrated IDM) drives the followers of
      every test platoon inside SUMO, one batched forward pass per step through
      `cpidlm/simulation/sumo_online.py` (libsumo, speed mode 0, ballistic steps, a plan
      encoded every 10 steps); the leader follows its recorded speeds and the followers
      replay their first 5 s. The reference is the project's own closed loop of the same
      platoons with the same re-encoding (`closed_loop_states(horizon=10, replan=10)`).
      `guard_acted` / `online_guard_acted`: follower-steps where the closed loop's / the
      online collision guard held a follower back; there the two differ by construction
      (the rollout may stop a car within one step, a ballistic simulator cannot), and the
      LSTM's rows show it. These runs were trained for this section
      (`python train.py experiment=peer model=<cpidlm|lstm|idm> seed=<s>
      hydra.run.dir=multirun/peer33/<model>_seed<s>`); no test split was read for a
      choice.
    command: python -m cpidlm.simulation.sumo_online scenario=recorded runs_dir=multirun/peer33
    include: results/simulation/sumo_recorded.md
    include_source: multirun/peer33/sumo_online/recorded/tables.md
  - id: sumo_ring
    status: final
    title: "The ring road of Sugiyama et al. (2008) in SUMO: 22 cars on 230 m, driven online by each run, 300 s, three ring seeds"
    about: >-
      `python -m cpidlm.simulation.sumo_online runs_dir=multirun/peer33
      "exported=[multirun/peer33/cpidlm_seed0,multirun/peer33/cpidlm_seed1,multirun/peer33/cpidlm_seed2]"`
      (`cpidlm/simulation/sumo_ring.py`, `cpidlm/simulation/ring_waves.py`): the cars start
      at rest, spaced uniformly with offsets of 0.5 m std (ring seeds 0-2), drive on SUMO's
      IDM for their first 5 s, then on the run (CPIDLM and LSTM: three training seeds x
      three ring seeds; the calibrated IDM run: three ring seeds). `exported static IDM`:
      SUMO's IDM with the vTypes of `python export.py` of each CPIDLM run (22 of its 64
      test drivers drawn per ring seed), driven by SUMO; `sumo_krauss`: SUMO's default
      model. Measures over the second half of each run: the wave's ground-frame speed
      (km/h, negative: against the traffic; the experiment's waves moved at about -15 to
      -20 km/h), the speed's std and 5-95 % range per car, the dominant period of a car's
      speed, the first time the cars' speeds differ by more than 1 m/s (onset), the share
      of standing car-steps, the smallest gap; `guarded`: car-steps the online collision
      guard held back (what the run alone would have driven into the car ahead);
      `collisions`: SUMO's overlaps; `real_time_factor`: of the whole run, beside other
      work. The time-space diagram shows the first run of each model.
    command: python -m cpidlm.simulation.sumo_online runs_dir=multirun/peer33 "exported=[...]"
    include: results/simulation/sumo_ring.md
    include_source: multirun/peer33/sumo_online/ring/tables.md
    reader_include: true
    figures: [results/simulation/sumo_ring_time_space.png]
  - id: sumo_highway
    status: final
    title: "A 3-lane highway with an on-ramp in SUMO: SUMO changes lanes, each run follows cars online; throughput and the fundamental diagram against NGSIM I-80"
    about: >-
      `python -m cpidlm.simulation.sumo_online scenario=highway runs_dir=multirun/peer33`
      (`cpidlm/simulation/sumo_highway.py`): 800 m upstream, a 250 m merge section whose
      acceleration lane ends, 700 m downstream; random flows of 4,800 veh/h on the main
      road and 900 veh/h on the ramp for 420 s, the first 120 s left out; SUMO's LC2013
      changes lanes, every car follows on the run once it has 5 s of history behind a
      leader. The second table: the median speed of every car-step on the main road by
      its density (1 / (gap + leader length), veh/km in its lane), beside the same points
      of every follower sample of the NGSIM I-80 platoons the runs were trained and tested
      on (congested traffic: the recorded speeds stay below about 16 m/s). One traffic
      seed.
    command: python -m cpidlm.simulation.sumo_online scenario=highway runs_dir=multirun/peer33
    include: results/simulation/sumo_highway.md
    include_source: multirun/peer33/sumo_online/highway/tables.md
    figures: [results/simulation/sumo_highway_fundamental_diagram.png]
  - id: driver_stability
    status: final
    title: "String stability of the exported drivers: IDM's linear criterion at each driver's median parameters and equilibrium speed"
    about: >-
      `python -m cpidlm.simulation.driver_stability "exports={cpidlm: [multirun/peer33/cpidlm_seed0,
      multirun/peer33/cpidlm_seed1, multirun/peer33/cpidlm_seed2], idm: [multirun/peer33/idm_seed0]}"
      out_dir=multirun/peer33/driver_stability` (`cpidlm/physics/string_stability.py`):
      a platoon in equilibrium damps a small disturbance on its way upstream at every
      frequency when f_v^2 / 2 - f_dv f_v - f_s >= 0 (partials of the project's IDM at the
      equilibrium gap). The share of the 64 exported test drivers that are string
      unstable, per equilibrium speed below their v0 (mean over the three CPIDLM seeds;
      the calibrated IDM is one parameter set for all drivers). CPIDLM's physics branch
      learns a small a_max (the drivers' median 0.15-0.19 m/s^2 over the three seeds) and
      a short T (0.26-0.36 s), while its data branch carries most of the acceleration (k
      0.76-0.87): its IDM parameters alone are not a stable driver, which the ring's
      exported rows show as well.
    command: python -m cpidlm.simulation.driver_stability "exports={...}" out_dir=multirun/peer33/driver_stability
    include: results/simulation/driver_stability.md
    include_source: multirun/peer33/driver_stability/tables.md
    figures: [results/simulation/driver_string_stability.png]
  - id: sumo_speed
    status: final
    title: "Online driving speed: real-time factor by fleet size, and single-window latency of every model"
    command: python benchmarks/bench_sumo_online.py --run multirun/peer33/cpidlm_seed0 --out results/simulation/sumo_speed.md
    include: [results/simulation/sumo_speed.md, results/simulation/sumo_speed_latency.md]
    reader_include: [0]   # RESULTS.md: the real-time factor; the log has the latencies too
  - id: sam_ngsim
    status: final
    title: "SAM causal graph of the NGSIM I-80 platoons' training split (the CGAT prior of the causal models)"
    about: >-
      First the default settings (`cpidlm/configs/causal/sam.yaml`: the residual objective of the
      CPIDLM paper's eq. 5 with pairwise orientation), which the causal models' configs
      (`cpidlm/configs/model/c*.yaml`) now use. Then the adversarial SAM graph: this is the graph the
      causal models of the group-split tables above were trained with, while their configs
      pinned its settings. Last, the adversarial SAM with additive-noise
      generators. v_lead, v and dv are exactly related (dv = v_lead - v), so the edges among
      them are not identifiable from the data alone.
    command: python -m cpidlm.causal.discover data=ngsim_i80_platoons
    include:
      - results/causal/ngsim_sam_residual/causal_graph.md
      - results/causal/ngsim_sam_joint/causal_graph.md
      - results/causal/ngsim_sam_additive/causal_graph.md
    figures: [results/causal/ngsim_sam_residual/causal_graph.png, results/causal/ngsim_sam_joint/causal_graph.png]
  - id: sam_car_following
    status: final
    reader_include: true
    title: "SAM on synthetic car following with a known mechanism (a from v, gap and dv), held-out seeds"
    about: >-
      IDM platoons with driver noise (`cpidlm/data/synthetic.py`): the edges into a are
      known. The sample settings (`samples` of `cpidlm/configs/causal/sam.yaml`) were chosen on other
      seeds; these held-out seeds were run once with them.
    command: python benchmarks/sam_car_following.py --seeds holdout --set nruns=2 --out results/causal/sam_car_following_holdout
    include: results/causal/sam_car_following_holdout/sam_car_following.md
  - id: sam_ngsim_variants
    status: validation
    title: "SAM's sample settings on the NGSIM I-80 data (the edges into a): the defaults with 8 runs (group split's and peer split's training platoons), then the variants"
    command: python benchmarks/sam_ngsim.py data=ngsim_i80_platoons
    include:
      - results/causal/ngsim_default_8runs.md
      - results/causal/peer_default_8runs/causal_graph.md
      - results/causal/ngsim_variants/ngsim_i80_platoons_variants.md
      - results/causal/ngsim_variants/ngsim_i80_pairs_variants.md
  - id: sam_workers
    status: final
    title: "SAM wall time with 1 and 2 worker processes (`causal.workers`)"
    command: python -m cpidlm.causal.discover data=ngsim_i80_platoons causal.workers=2 cache=false
    include: results/causal/sam_workers_timing.md
  - id: sam_recovery
    status: final
    title: "SAM on known non-linear DAGs (2,000 samples per graph, 5-8 variables)"
    about: >-
      Target: mean recall >= 80 %, mean FDR <= 20 %. Settings were chosen on the
      tuning graphs (`dev`, `dev_extra`). `holdout` was fixed (revision 238613b) before any run
      on it and run once, with the final defaults; `test` had already judged two earlier
      candidates. First `holdout` again with the final defaults and the SAM package of this
      revision (run beside two trainings, hence the longer times). Then the held-out dense
      graphs (`dense_holdout`, >= 1.5 edges per variable, none used for any choice), run
      once with the final defaults and two workers: the target is not met there; the
      skeletons are mostly right (skeleton F1 0.84) and the misses are orientations. Then
      the default settings
      (residual objective, pairwise orientation,
      gates held for the first 30 % of the steps) on dev (run with the same settings as
      `--set` overrides before they became the defaults), dev_extra, holdout and test. Then
      the earlier adversarial SAM (joint-noise generators, revision 23c9811),
      then its additive-noise variant. The orientation step (`reorient: entropy`, SAM's
      skeleton oriented as an additive-noise model, `cpidlm/causal/orient.py`) comes first:
      on fresh dense held-out graphs (`dense_fresh`, fixed before any run on them, run
      once), then applied after the fact to the saved SAM matrices of the sparse held-out
      graphs and of the tuning graphs it was chosen on, then to the true skeletons of the
      dense tuning graphs (entropy, then hsic), then to SAM's NGSIM graph.
    command: python benchmarks/sam_recovery.py --graphs holdout
    include:
      - results/causal/sam_recovery_reorient_dense_fresh/sam_recovery.md
      - results/causal/sam_reorient_holdout/sam_reorient.md
      - results/causal/sam_reorient_dev/sam_reorient.md
      - results/causal/sam_reorient_dev_extra/sam_reorient.md
      - results/causal/sam_reorient_true_skeletons/sam_reorient.md
      - results/causal/sam_reorient_true_skeletons_hsic/sam_reorient.md
      - results/causal/ngsim_reorient/ngsim_i80_platoons.md
      - results/causal/sam_recovery_final_holdout/sam_recovery.md
      - results/causal/sam_recovery_final_dense_holdout/sam_recovery.md
      - results/causal/sam_recovery_residual_dev.md
      - results/causal/sam_recovery_residual_dev_extra.md
      - results/causal/sam_recovery_residual_holdout.md
      - results/causal/sam_recovery_residual_test.md
      - results/causal/sam_recovery_joint/sam_recovery.md
      - results/causal/sam_recovery_additive_dev.md
      - results/causal/sam_recovery_additive_dev_extra.md
      - results/causal/sam_recovery_additive_test.md
  - id: drivers
    status: final
    title: "Driver models on real data: per-driver calibration, personalised energy, categories"
    command: python -m cpidlm.drivers.personal
    include:
      - results/drivers/README.md
      - results/drivers/energy_compare_ngsim_test/tables.md
    figures: [results/drivers/personal_energy_ngsim_test/energy_errors.png]
  - id: vehicle
    status: final
    title: "Vehicle state estimation: the EKF on the 5-DOF bicycle model (environments A-D x tyre subsets 1-4)"
    command: python -m cpidlm.vehicle.experiment; python -m cpidlm.vehicle.slip_sweep
    include: [results/vehicle/tables.md, results/vehicle/slip_sweep/tables.md]
    figures: [results/vehicle/velocities.png, results/vehicle/slip_sweep/slip_sweep.png]
