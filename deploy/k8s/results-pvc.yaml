# The shared volume the shards stream to and the merge reads (ReadWriteMany: every pod of
# the Indexed Job mounts it). Use a storage class of your cluster that supports it (NFS,
# CephFS, EFS, Filestore, ...).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: bliss-results
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 5Gi
