# fringe::tracking arrives with its issue; the folder holds its place in the layer order.
