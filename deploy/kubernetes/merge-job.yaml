# Joins the shards of deploy/kubernetes/indexed-job.yaml once it has
# completed (`kubectl wait --for=condition=complete job/rotordaq-big`).
# It fails, naming the missing runs, when a shard is incomplete.
apiVersion: batch/v1
kind: Job
metadata:
  name: rotordaq-big-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      securityContext:
        fsGroup: 10001
      containers:
        - name: merge
          image: registry.example.com/rotordaq:0.1.0
          command: ["sh", "-c"]
          args:
            - exec rotordaq dataset merge /data/big/shard-* -o /data/big/all
          resources:
            requests: { cpu: "2", memory: 1Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: rotordaq-data }
