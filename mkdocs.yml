site_name: stt_env
site_description: Spatiotemporal-tube control for multi-agent temporal reach-avoid-stay tasks
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
markdown_extensions:
  - tables
  - fenced_code
  - toc:
      permalink: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
exclude_docs: |
  gen_tables.py
nav:
  - Home: index.md
  - Scenarios: scenarios.md
  - Tubes and verification: verification.md
  - Synthesis: synthesis.md
  - A fresh task every episode: bank.md
  - Environment: environment.md
  - Controller: controller.md
  - Tube shield: shield.md
  - Rigid-body robots: rigid.md
  - Learned baseline (PPO): learned.md
  - Evaluation: evaluation.md
  - Names: names.md
  - RL libraries: rl.md
  - CLI: cli.md
  - Benchmark suite: suite.md
  - STL tasks: stl.md
  - Benchmarks: benchmarks.md
