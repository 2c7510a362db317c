# uvu build as a Kubernetes Indexed Job (one pod per part, JOB_COMPLETION_INDEX = I of
# N = completions), then a merge Job. Both mount one ReadWriteMany volume (claim
# `uvu-data`) holding the raw folder (/data/raw) and the output (/data/built); the image
# `uvu` is one you build with the uvu binary on its PATH.
#
#   kubectl apply -f deploy/k8s/build.yaml --selector=step=build
#   kubectl wait --for=condition=complete --timeout=24h job/uvu-build
#   kubectl apply -f deploy/k8s/build.yaml --selector=step=merge
#
# A pod that fails is restarted (backoffLimit) and resumes its part: `uvu build` skips
# the chunks it finished. Keep N in the two places below equal to `completions`.
# Not run in this project's CI (no cluster here); deploy/slurm is, on a local Slurm.
apiVersion: batch/v1
kind: Job
metadata:
  name: uvu-build
  labels: {step: build}
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimit: 32
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: build
          image: uvu
          command: ["sh", "-c"]
          args:
            - >-
              exec uvu build --source bvh --input /data/raw
              --out /data/built/shard-$JOB_COMPLETION_INDEX
              --shard $JOB_COMPLETION_INDEX/16 --jobs 2
          resources:
            requests: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: uvu-data}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: uvu-merge
  labels: {step: merge}
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: uvu
          command: ["sh", "-c"]
          args:
            - >-
              exec uvu merge $(for d in /data/built/shard-*; do printf -- '--data %s ' "$d"; done)
              --out /data/built/dataset
          resources:
            requests: {cpu: "2", memory: 8Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: uvu-data}
