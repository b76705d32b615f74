# A season on Kubernetes: an Indexed Job whose pods each run `lapmcap batch` on one
# shard of the manifest. Kubernetes sets JOB_COMPLETION_INDEX (0..completions-1) in each
# pod; --shards must equal `completions`. Every pod writes only the files of its own
# sessions into the shared volume; rerunning the Job skips what is up to date. A pod
# exits 1 when some of its sessions failed (error rows in the dataset): backoffLimit 0
# keeps Kubernetes from retrying that deterministic outcome.
#
#   kubectl apply -f examples/k8s-indexed-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: lapmcap-season
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: lapmcap
          image: ghcr.io/example/lapmcap:0.1.0   # an image with the lapmcap binary
          args:
            - batch
            - --manifest
            - /season/manifest.txt
            - --out
            - /season/dataset
            - --shards
            - "8"
            - --quiet
          env:
            - name: RAYON_NUM_THREADS
              value: "2"
          resources:
            requests: { cpu: "2", memory: 8Gi }
            limits: { cpu: "2", memory: 8Gi }
          volumeMounts:
            - name: season
              mountPath: /season
      volumes:
        - name: season
          persistentVolumeClaim:
            claimName: season-2026   # ReadWriteMany: the manifest, the logs, the dataset
