# The merge step of deploy/study/kubernetes.yaml, once job/railrig-study is complete:
# /results/shard-* -> /results/merged (study.md, study.json, study_sperling.svg).
apiVersion: batch/v1
kind: Job
metadata:
  name: railrig-study-merge
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: railrig:0.1.0
          command: ["/opt/railrig/deploy/study/merge.sh", "/results"]
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: railrig-study-results }
