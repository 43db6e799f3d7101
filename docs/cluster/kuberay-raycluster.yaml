# Illustrative KubeRay RayCluster for lfd-arena (needs the KubeRay operator installed).
# The image is a placeholder: build it from Ray's image of the same Ray and Python
# versions, with lfd-arena installed, e.g.
#
#   FROM rayproject/ray:2.61.0-py311-cpu
#   COPY --chown=ray . /home/ray/lfd-arena
#   RUN pip install -q torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu \
#    && pip install -q -e /home/ray/lfd-arena
#
# and push it to a registry your cluster pulls from. Then:
#
#   kubectl apply -f docs/cluster/kuberay-raycluster.yaml
#   kubectl exec -it <head pod> -- lfd-arena tournament --address auto --out /home/ray/runs
#
# (the run directory is written on the head pod, where the recorder actor lives: mount a
# volume there, or copy it out with `kubectl cp`). No credentials are held here.
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: lfd-arena
spec:
  rayVersion: "2.61.0"  # must match the Ray in the image
  authOptions:
    mode: token
  headGroupSpec:
    rayStartParams:
      include-dashboard: "false"
      num-cpus: "2"
    template:
      spec:
        containers:
          - name: ray-head
            image: registry.example/lfd-arena:0.1.0
            env:
              - name: RERUN_ANALYTICS
                value: "false"
            resources:
              requests: {cpu: "2", memory: 8Gi}
              limits: {cpu: "2", memory: 8Gi}
            ports:
              - containerPort: 6379
                name: gcs
  workerGroupSpecs:
    - groupName: cpu-workers
      replicas: 2
      minReplicas: 2
      maxReplicas: 2
      rayStartParams:
        num-cpus: "4"
      template:
        spec:
          containers:
            - name: ray-worker
              image: registry.example/lfd-arena:0.1.0
              resources:
                requests: {cpu: "4", memory: 16Gi}
                limits: {cpu: "4", memory: 16Gi}
