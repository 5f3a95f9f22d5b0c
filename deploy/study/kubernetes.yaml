# A study on Kubernetes: an Indexed Job, one pod per shard (JOB_COMPLETION_INDEX), results on a
# shared volume; then the merge Job below. The image holds `rig` on PATH and this repository's
# deploy/study/ and rig/config + gains (deploy/study/Containerfile builds it); the spec
# comes from a ConfigMap:
#
#   kubectl create configmap railrig-study-spec --from-file=study.toml=deploy/study/example.toml
#   kubectl apply -f deploy/study/kubernetes.yaml          # the shards, then:
#   kubectl wait --for=condition=complete job/railrig-study --timeout=24h
#   kubectl apply -f deploy/study/kubernetes-merge.yaml
#
# SHARDS must equal `completions`. A pod that is retried skips the runs its shard already wrote.
apiVersion: batch/v1
kind: Job
metadata:
  name: railrig-study
spec:
  completionMode: Indexed
  completions: 10
  parallelism: 10
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: railrig:0.1.0
          command: ["/opt/railrig/deploy/study/shard.sh", "/spec/study.toml", "/results"]
          env:
            - name: SHARDS
              value: "10"
            - name: JOBS
              value: "2"
          resources:
            requests: { cpu: "2", memory: 2Gi }
            limits: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: spec, mountPath: /spec, readOnly: true }
            - { name: results, mountPath: /results }
      volumes:
        - name: spec
          configMap: { name: railrig-study-spec }
        - name: results
          persistentVolumeClaim: { claimName: railrig-study-results }
