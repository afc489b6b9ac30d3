# A `rotordaq dataset` sweep as a Kubernetes Indexed Job: pod I runs shard
# I of N into /data/big/shard-I on a shared (ReadWriteMany) volume; a pod
# that dies is retried and resumes its shard. Then
# deploy/kubernetes/merge-job.yaml joins the shards (docs/datasets.md).
#
# The sweep file, its base run config and the rig file come from a
# ConfigMap:
#   kubectl create configmap big-sweep --from-file=sweep.toml \
#       --from-file=paper_case1_loose.toml --from-file=reference_rig.toml
# (with `base = "paper_case1_loose.toml"` in the sweep). The image is built
# by deploy/kubernetes/Dockerfile. Keep `completions`, `parallelism` and
# SHARDS equal to N, and --jobs equal to the CPU request.
apiVersion: batch/v1
kind: Job
metadata:
  name: rotordaq-big
spec:
  completionMode: Indexed
  completions: 16           # N shards
  parallelism: 16
  backoffLimitPerIndex: 3   # retries per shard (Kubernetes 1.29+)
  template:
    spec:
      restartPolicy: Never
      securityContext:
        fsGroup: 10001      # the image's user may write the volume
      containers:
        - name: rotordaq
          image: registry.example.com/rotordaq:0.1.0
          env:
            - { name: SHARDS, value: "16" }
            - { name: CPUS, value: "8" }
          command: ["sh", "-c"]
          args:
            - >-
              exec rotordaq dataset /sweep/sweep.toml
              -o /data/big/shard-$JOB_COMPLETION_INDEX
              --shard $JOB_COMPLETION_INDEX/$SHARDS
              --jobs $CPUS --features
          resources:
            requests: { cpu: "8", memory: 4Gi }
            limits: { cpu: "8", memory: 4Gi }
          volumeMounts:
            - { name: sweep, mountPath: /sweep, readOnly: true }
            - { name: data, mountPath: /data }
      volumes:
        - name: sweep
          configMap: { name: big-sweep }
        - name: data
          persistentVolumeClaim: { claimName: rotordaq-data }  # ReadWriteMany
