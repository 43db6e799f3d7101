# Illustrative Ray cluster-launcher config for lfd-arena on machines you already have
# (Ray's "local" provider: fixed hosts reached over SSH). The host names and the user are
# placeholders; replace them with yours. Nothing here holds a credential.
#
#   ray up docs/cluster/ray-cluster.yaml          # installs lfd-arena, starts head + workers
#   ray attach docs/cluster/ray-cluster.yaml      # a shell on the head node, then:
#   lfd-arena tournament --address auto --out runs
#   ray down docs/cluster/ray-cluster.yaml
#
# Every node must run the same Python (3.11) and the same Ray as the machine that runs
# `ray up`; the setup commands below install the same lfd-arena checkout everywhere.
cluster_name: lfd-arena

provider:
  type: local
  head_ip: head.cluster.example
  worker_ips:
    - worker-1.cluster.example
    - worker-2.cluster.example

auth:
  ssh_user: lfd
  # ssh_private_key: ~/.ssh/id_ed25519   # your own key; never commit it

min_workers: 2
max_workers: 2
upscaling_speed: 1.0
idle_timeout_minutes: 5

# The checkout this command runs from, copied to every node.
file_mounts:
  ~/lfd-arena: .
rsync_exclude:
  - "**/.git"
  - "runs/"

setup_commands:
  - python3.11 -m venv ~/lfd-venv
  # the CPU wheel of torch first (the default one pulls a multi-GB CUDA build)
  - ~/lfd-venv/bin/pip install -q torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
  - ~/lfd-venv/bin/pip install -q -e ~/lfd-arena
  - grep -q lfd-venv ~/.bashrc || echo 'source ~/lfd-venv/bin/activate' >> ~/.bashrc

head_start_ray_commands:
  - source ~/lfd-venv/bin/activate && ray stop
  - >-
    source ~/lfd-venv/bin/activate &&
    ray start --head --port=6379 --include-dashboard=false
    --autoscaling-config=~/ray_bootstrap_config.yaml

worker_start_ray_commands:
  - source ~/lfd-venv/bin/activate && ray stop
  - source ~/lfd-venv/bin/activate && ray start --address=$RAY_HEAD_IP:6379
