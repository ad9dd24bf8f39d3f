setting: pair        # pair | platoon (PROTOCOL.md prediction settings)
split: test
horizons: [1, 5, 10, 15, 20, 25, 30, 50]
stride: 5            # evaluation windows start every 5 steps
batch_size: 1024
reference_rows: true # constant speed and constant acceleration rows in every table
out_dir: null        # default: <run>/eval/<setting>-<split>
